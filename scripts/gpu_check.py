"""scripts/gpu-check's Python side: `devices` (list them, pick the GPU and the CPU reference) and `blunt` (Blunt Fin
timings, and the GPU's images against the CPU reference's)."""
import argparse
import datetime
import json
import math
import os
import pathlib
import signal
import statistics
import sys
import time

import numpy as np


def say(msg):
    print(f"{time.strftime('%H:%M:%S')} gpu-check: {msg}", flush=True)


def write_atomic(path, text):
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def kind(cl, d):
    for flag, name in ((cl.device_type.GPU, "GPU"), (cl.device_type.ACCELERATOR, "ACCEL"), (cl.device_type.CPU, "CPU")):
        if d.type & flag:
            return name
    return "OTHER"


def cmd_devices(a):
    """Write devices.txt; print `gpu=P:D`, `gpu_name=...`, `cpu=P:D`, `cpu_name=...` for the shell; exit 2
    without a GPU. The SPECs are vfray's (`vfray devices`), and so is the CPU reference: the CPU runtime the
    test suite would choose (vfray.device.default_cpu: PoCL if it builds, else another that builds)."""
    import pyopencl as cl

    from vfray.device import builds, default_cpu, find_device, list_devices, platforms
    from vfray.errors import VfrayError

    lines, plat_names = [], []
    try:
        devs = list_devices()
        plats = platforms()
    except VfrayError as exc:
        devs, plats = [], []
        lines.append(f"no OpenCL platform ({exc})")
    for p_i, plat in enumerate(plats):
        plat_names.append(plat.name.strip())
        lines.append(f"platform {p_i}: {plat.name.strip()} | {plat.vendor.strip()} | {plat.version.strip()}")
        for s, _p, d in devs:
            if d.platform.int_ptr != plat.int_ptr:
                continue
            ok, why_not = builds(d)
            lines.append(f"  {s}  {kind(cl, d):5s} {d.name.strip()} | {d.version.strip()} | driver "
                         f"{d.driver_version.strip()} | {d.max_compute_units} CU, {d.max_clock_frequency} MHz, "
                         f"{d.global_mem_size / 2**30:.1f} GiB global, {d.local_mem_size // 1024} KiB local"
                         + ("" if ok else f"\n      does not build: {why_not}"))
    spec_of = {d.int_ptr: s for s, _p, d in devs}
    cpu = default_cpu(devs) if devs else None
    gpu, why = None, ""
    if a.device:
        try:
            gpu = find_device(a.device)
        except VfrayError as exc:
            why = f"--device {a.device}: {exc}"
        else:
            if kind(cl, gpu) == "CPU" and not a.allow_cpu:
                gpu, why = None, f"--device {a.device} is a CPU ({gpu.name.strip()}), not a GPU"
    else:
        gpu = next((d for _s, _p, d in devs if kind(cl, d) == "GPU"), None)
        if gpu is None and a.allow_cpu:  # testing the script: the CPU reference stands in for the GPU too
            gpu = cpu or (devs[0][2] if devs else None)
        if gpu is None:
            why = f"no OpenCL GPU found (platforms: {', '.join(plat_names) or 'none'})"
    cpus = [d for _s, _p, d in devs if kind(cl, d) == "CPU"]
    no_cpu = ("no OpenCL CPU runtime here" if not cpus else
              "no CPU runtime builds here (" + "; ".join(f"{d.platform.name.strip()}: {builds(d)[1]}" for d in cpus)
              + ")")
    lines.append("")
    lines.append(f"GPU under test: {spec_of[gpu.int_ptr]} {gpu.name.strip()} [{gpu.platform.name.strip()}]" if gpu
                 else f"GPU under test: none: {why}")
    lines.append(f"CPU reference: {spec_of[cpu.int_ptr]} {cpu.name.strip()} [{cpu.platform.name.strip()}]" if cpu
                 else f"CPU reference: none: {no_cpu}")
    write_atomic(pathlib.Path(a.out), "\n".join(lines) + "\n")
    if gpu is None:
        print(f"gpu-check: {why}", file=sys.stderr)  # the one line; the listing is in devices.txt
        return 2
    print("\n".join(lines), file=sys.stderr)
    print(f"gpu={spec_of[gpu.int_ptr]}")
    print(f"gpu_name={gpu.name.strip()} [{gpu.platform.name.strip()}]")
    print(f"cpu={spec_of[cpu.int_ptr] if cpu else ''}")
    print(f"cpu_name={f'{cpu.name.strip()} [{cpu.platform.name.strip()}]' if cpu else no_cpu}")
    return 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _finite(x):
    return float(x) if math.isfinite(x) else None


def cmd_blunt(a):
    """Blunt Fin, paper-z, pinned TF: GPU timings for every scheduler x cache and size, then the CPU reference's
    images."""
    signal.signal(signal.SIGTERM, _interrupt)  # `timeout`: keep what was measured
    signal.signal(signal.SIGINT, _interrupt)
    from vfray import datasets as registry
    from vfray import schedulers as S
    from vfray.device import open_device
    from vfray.errors import InputError
    from vfray.pipeline import Pipeline as Renderer  # one mesh on one device (vfray.Renderer holds these)
    from vfray.study.pinned import pinned_tf
    from vfray.study.results import git_commit

    out = pathlib.Path(a.out)
    sizes = [int(s) for s in a.sizes.split(",")]
    ds = registry.with_view(registry.get("blunt_fin"), "paper-z")
    try:
        registry.paths(ds)  # in vfray.datasets.data_dir(): the package's own data, or $VFRAY_DATA
    except InputError as exc:
        print(f"SUMMARY blunt_fin: FAIL {exc}", flush=True)
        return 1
    source = str(registry.data_dir() / "blunt_fin")
    t0 = time.perf_counter()
    mesh = registry.load_prepared(ds)   # the TetMesh the renderer and the study take
    tf = pinned_tf(mesh)
    say(f"blunt_fin: {mesh.summary()} from {source} in {time.perf_counter() - t0:.1f} s")
    gpu = open_device(a.gpu)
    ref = open_device(a.cpu) if a.cpu else None
    # every scheduler x cache at the device's packet width (1 on a GPU), then the default (auto), packets forced
    # on the GPU (the CPU's SIMD walk, which a GPU must build and run alike) and a perspective view
    configs = ([(n, c, 0, "paper-z") for n in S.distributors() for c in ("none", "hash")]
               + [("auto", "none", 0, "paper-z"), ("tile", "none", 16, "paper-z"), ("ray", "none", 8, "paper-z"),
                  ("tile", "none", 0, "iso-fov30"), ("tile", "none", 16, "iso-fov30"), ("ray", "none", 0, "iso-fov30")])

    def camera(rec):
        if rec["view"] == "paper-z":
            return ds.view.camera(mesh.bounds, rec["size"])
        from vfray.camera import Camera

        lo, hi = mesh.bounds
        c, r = 0.5 * (lo + hi), float(np.linalg.norm(hi - lo))
        return Camera(eye=c + 1.5 * r * np.ones(3) / 3 ** 0.5, center=c, up=(0, 0, 1), width=rec["size"],
                      height=rec["size"], fov=30)

    def scheduler(rec):
        packet = {"packet": rec["packet"]} if rec["packet"] else {}
        return S.create(rec["scheduler"], face_cache=rec["cache"], **packet)

    def key(rec):
        return rec["size"], rec["scheduler"], rec["cache"], rec["packet"], rec["view"]

    doc = {"dataset": "blunt_fin", "view": ds.view.text, "tf": "vfray.study.pinned.pinned_tf",
           "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"), "code": git_commit(),
           "gpu": {"spec": a.gpu, **gpu.info()}, "cpu_reference": {"spec": a.cpu, **ref.info()} if ref else None,
           "repeat": a.repeat, "tolerance": a.tol, "cpu_sizes": [s for s in sizes if s <= a.cpu_max] if ref else [],
           "records": [{"size": size, "scheduler": n, "cache": c, "packet": w, "view": v, "cpu": None,
                        "error": "not run: stopped before it"} for size in sizes for n, c, w, v in configs]}
    recs = doc["records"]

    def save():
        write_atomic(out / "blunt_fin.json", json.dumps(doc, indent=1) + "\n")
        write_atomic(out / "blunt_fin.md", markdown(doc, gpu, ref))

    images, cost, interrupted = {}, {}, False
    try:
        # 1. the GPU: warm-up, then REPEAT timed renders of every configuration at every size
        renderer = Renderer(mesh, gpu)
        for rec in recs:
            size, name, cache = rec["size"], rec["scheduler"], rec["cache"]
            cam = camera(rec)
            if time.time() + cost.get(size, 0.0) > a.deadline:
                rec["error"] = "not run: out of time"
                continue
            rec["error"] = "stopped while it ran"
            t1 = time.time()
            try:
                sched = scheduler(rec)
                rec["label"] = sched.label() + ("" if rec["view"] == "paper-z" else f" {rec['view']}")
                rec["build_s"] = renderer.warm_build(sched)
                renderer.render(cam, tf, sched)
                runs = [renderer.render(cam, tf, sched) for _ in range(a.repeat)]
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # one configuration failing must not hide the others
                rec["error"] = f"{type(exc).__name__}: {exc}"
                say(f"blunt_fin {size}^2 {name}+{cache}: FAILED {rec['error']}")
                continue
            del rec["error"]
            st = [r.stats for r in runs]
            tr = statistics.median(s["timings_s"]["traverse"] for s in st)
            last = st[-1]
            rec["label"] = sched.label() + ("" if rec["view"] == "paper-z" else f" {rec['view']}")  # auto(...)
            rec.update(traverse_ms=1e3 * tr, total_ms=1e3 * statistics.median(s["timings_s"]["total"] for s in st),
                       traverse_all_ms=[1e3 * s["timings_s"]["traverse"] for s in st],
                       total_all_ms=[1e3 * s["timings_s"]["total"] for s in st],
                       device_traverse_ms=1e3 * statistics.median(s["device_s"].get("traverse", 0.0) for s in st),
                       rays=last["rays"], cell_steps=last["cell_steps"],
                       steps_per_s=last["cell_steps"] / tr if tr > 0 else 0.0,
                       lost_rays=last["lost_rays"], lost_detail=last["lost_detail"])
            if ref is not None and size <= a.cpu_max:
                images[key(rec)] = runs[-1].image
            cost[size] = max(cost.get(size, 0.0), time.time() - t1)
            say(f"blunt_fin {size}^2 {rec['label']:18s} traverse {rec['traverse_ms']:9.2f} ms  total "
                f"{rec['total_ms']:9.2f} ms  {rec['steps_per_s'] / 1e6:8.1f} M steps/s  lost {rec['lost_rays']}")
            save()
        # 2. the CPU reference: the same frames once each, compared with the GPU's images
        renderer_p, pcost = (Renderer(mesh, ref) if ref is not None else None), 0.0
        if ref is not None and images:
            for rec in recs:
                if key(rec) not in images:
                    continue
                if time.time() + pcost > a.deadline:
                    rec["cpu"] = {"error": "not run: out of time"}
                    continue
                t1 = time.time()
                try:
                    res = renderer_p.render(camera(rec), tf, scheduler(rec))
                except KeyboardInterrupt:
                    raise
                except Exception as exc:
                    rec["cpu"] = {"error": f"{type(exc).__name__}: {exc}"}
                    say(f"blunt_fin {rec['size']}^2 {rec['label']} on the CPU: FAILED {rec['cpu']['error']}")
                    continue
                d = np.abs(images.pop(key(rec)).astype(np.float64) - res.image).reshape(-1, 4).max(axis=0)
                worst = float(d.max())
                rec["cpu"] = {"max_diff": [_finite(x) for x in d], "max": _finite(worst),
                               "pass": bool(worst <= a.tol), "traverse_ms": 1e3 * res.stats["timings_s"]["traverse"],
                               "lost_rays": res.stats["lost_rays"]}
                pcost = max(pcost, time.time() - t1)
                say(f"blunt_fin {rec['size']}^2 {rec['label']:18s} GPU vs CPU max diff {worst:.2e} "
                    f"{'pass' if worst <= a.tol else 'FAIL'}")
                save()
        # 3. the GPU and the CPU reference sharing one frame's blocks (vfray.parallel.distribute): within the
        # tolerance of the CPU alone
        if ref is not None and time.time() + 2 * pcost < a.deadline:
            from vfray.parallel import distribute

            size = min(sizes)
            cam, sched = ds.view.camera(mesh.bounds, size), S.create("tile")
            pipes = distribute.pipelines_for(mesh, [gpu, ref])
            for p in pipes:
                p.warm_build(sched)
            both, st, _ = distribute.render_image(pipes, cam, tf, sched)
            alone = renderer_p.render(cam, tf, sched).image
            worst = float(np.abs(both.astype(np.float64) - alone).max())
            doc["mixed"] = {"size": size, "max": _finite(worst), "pass": bool(worst <= a.tol),
                            "devices": st["devices"], "lost_rays": st["lost_rays"]}
            say(f"blunt_fin {size}^2 GPU + CPU sharing the frame vs CPU alone: max diff {worst:.2e} "
                f"{'pass' if worst <= a.tol else 'FAIL'}; rays " + ", ".join(f"{d['name']} {d['rays']}"
                                                                          for d in st["devices"]))
    except KeyboardInterrupt:
        interrupted = True
        say("blunt_fin: stopped (time out or interrupt); keeping what was measured")
    save()
    timed = [r for r in recs if "traverse_ms" in r]
    cmp_due = [r for r in recs if r["size"] in doc["cpu_sizes"]]
    passed = [r for r in cmp_due if (r["cpu"] or {}).get("pass")]
    failed_cmp = [r for r in cmp_due if (r["cpu"] or {}).get("pass") is False]
    lost = sum(r["lost_rays"] for r in timed)
    best = []
    for size in sizes:
        rs = [r for r in timed if r["size"] == size and r["view"] == "paper-z"]
        if rs:
            b = min(rs, key=lambda r: r["traverse_ms"])
            best.append(f"{size}^2 {b['traverse_ms']:.2f} ms ({b['label']})")
    ok = (not interrupted and len(timed) == len(recs) and lost == 0 and len(passed) == len(cmp_due)
          and doc.get("mixed", {}).get("pass", True))
    print(f"SUMMARY blunt_fin: {'PASS' if ok else 'FAIL'} {len(timed)}/{len(recs)} configurations timed, lost rays "
          f"{lost}; " + (f"GPU vs the CPU reference within {a.tol:g}: {len(passed)}/{len(cmp_due)} ({len(failed_cmp)} "
                         f"over, {len(cmp_due) - len(passed) - len(failed_cmp)} not compared)" if ref else
                         "images not compared: no CPU reference (devices.txt)")
          + f"; best traverse: {', '.join(best) or '-'}",
          flush=True)
    return 0 if ok else 1


def markdown(doc, gpu, ref):
    from vfray.device import describe

    rows = ["| size | configuration | traverse ms | total ms | cell steps/s | lost rays | GPU-CPU max diff |",
            "|---:|---|---:|---:|---:|---:|---|"]
    for r in doc["records"]:
        p = r["cpu"]
        if r["size"] not in doc["cpu_sizes"]:
            diff = "–"
        elif p is None or "error" in p:
            diff = (p or {}).get("error", "not compared")
        else:
            diff = f"{p['max']:.1e} {'pass' if p['pass'] else '**FAIL**'}" if p["max"] is not None else "NaN **FAIL**"
        if "traverse_ms" in r:
            rows.append(f"| {r['size']}² | {r['label']} | {r['traverse_ms']:.2f} | "
                        f"{r['total_ms']:.2f} | {r['steps_per_s']:.3g} | {r['lost_rays']} | {diff} |")
        else:
            what = f"{r['scheduler']}+{r['cache']} packet {r['packet']} {r['view']}"
            rows.append(f"| {r['size']}² | {what} | – | – | – | – | {r.get('error', '')} |")
    best = ["", "Best per size (minimum over the paper-z configurations):", "",
            "| size | traverse ms | of | total ms | of |", "|---:|---:|---|---:|---|"]
    for size in sorted({r["size"] for r in doc["records"]}):
        rs = [r for r in doc["records"] if r["size"] == size and "traverse_ms" in r and r["view"] == "paper-z"]
        if rs:
            t = min(rs, key=lambda r: r["traverse_ms"])
            f = min(rs, key=lambda r: r["total_ms"])
            best.append(f"| {size}² | {t['traverse_ms']:.2f} | {t['label']} | {f['total_ms']:.2f} | {f['label']} |")
    head = [f"# Blunt Fin on {gpu.name}", "",
            f"GPU: {describe(gpu.device)}; CPU reference: {describe(ref.device) if ref else 'none'}.",
            f"View {doc['view']} (and iso-fov30: the iso direction at a 30° field of view); the study's pinned "
            f"transfer function. Medians of {doc['repeat']} renders after a "
            f"warm-up (host wall time); the CPU reference renders once at "
            f"{', '.join(f'{s}²' for s in doc['cpu_sizes']) or 'no size'}, images compared to {doc['tolerance']:g} "
            f"(max abs difference over the RGBA channels). "
            f"{doc['date']}, code {doc['code']}.", ""]
    return "\n".join(head + rows + best) + "\n"


def main():
    ap = argparse.ArgumentParser(prog="gpu-check (python)")
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("devices")
    d.add_argument("--device")
    d.add_argument("--allow-cpu", action="store_true")
    d.add_argument("--out", required=True)
    b = sub.add_parser("blunt")
    b.add_argument("--gpu", required=True)
    b.add_argument("--cpu", help="the CPU reference's SPEC (none: the images are not compared)")
    b.add_argument("--sizes", required=True)
    b.add_argument("--repeat", type=int, default=3)
    b.add_argument("--cpu-max", type=int, default=1024, help="the largest size the CPU reference renders")
    b.add_argument("--tol", type=float, default=1e-5)
    b.add_argument("--deadline", type=float, required=True, help="epoch seconds: start nothing after it")
    b.add_argument("--out", required=True)
    a = ap.parse_args()
    return cmd_devices(a) if a.cmd == "devices" else cmd_blunt(a)


sys.exit(main())
