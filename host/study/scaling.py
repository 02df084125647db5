"""`scripts/scaling`: 1 and 2 MPI ranks, image and data mode, on the paper's datasets, with the study's view and TF.

Each case is one `mpiexec -n N vfray render … --distribute MODE --repeat R --stats` run (R timed frames after a
warm-up, medians), the CPU runtime limited to one thread per rank with its own variable (vfray.study.threads) so
that 2 ranks on 2 cores compare with 1 rank honestly. The camera is the dataset's own view (vfray.datasets, the
harness's default, or --view paper-z) given to the command line as --eye/--center/--up/--ortho; the TF is
vfray.study.pinned's, written once per dataset as JSON. Writes OUT/scaling.json (every case's raw stats and the
load around it), OUT/table.md, and with --model OUT/model.md (vfray.study.scaling_model). `--model` alone
remakes the tables and the model from OUT/scaling.json, measuring nothing.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

from .. import datasets as registry
from ..errors import UsageError
from ..output import atomic_path, write_json
from .pinned import pinned_tf
from .threads import thread_env, thread_method

DATASETS = ("blunt_fin", "lox_post", "combustor")
KEEP = ("device", "scheduler", "width", "height", "rays", "segments", "cell_steps", "visible_faces",
        "max_depth_complexity", "lost_rays", "timings_s", "timings_all_s", "devices", "repeat",
        "device_mesh_bytes", "device_mesh_bytes_per_tet", "bands")


def loadavg() -> list[float]:
    """The 1, 5 and 15 minute load averages (the machine is shared)."""
    try:
        return [float(x) for x in pathlib.Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:
        return [float("nan")] * 3


def scene(key: str, view: str, size: int, folder: pathlib.Path) -> dict:
    """Dataset KEY's input files, camera arguments and pinned TF (written to FOLDER/KEY.tf.json)."""
    ds = registry.with_view(registry.get(key), view)
    paths = registry.paths(ds)
    mesh = registry.load_prepared(ds)
    cam = ds.view.camera(mesh.bounds, size)
    tf_path = folder / f"{key}.tf.json"
    write_json(tf_path, pinned_tf(mesh).to_dict())
    args = [paths["mesh"], "--scalar", ds.scalar, "--tf", str(tf_path), "--width", str(size), "--height", str(size)]
    if paths["q"]:
        args += ["--q", paths["q"]]
    for name, v in (("--eye", cam.eye), ("--center", cam.center), ("--up", cam.up)):
        args += [name] + [repr(float(x)) for x in v]
    args += ["--ortho", repr(float(cam.ortho))]
    return {"key": key, "label": ds.label, "paper": ds.paper, "view": ds.view.text, "args": args,
            "tets": int(len(mesh.tets)), "pixels": size * size, "camera": dataclasses.asdict(cam)}


def run_case(mpiexec: str, sc: dict, mode: str, ranks: int, repeat: int, threads: int, timeout: float) -> dict:
    """One `mpiexec -n RANKS vfray render` of scene SC in MODE: the stats kept (KEEP) and the load around it."""
    with tempfile.TemporaryDirectory(prefix="vfray-scaling-") as tmp:
        stats = pathlib.Path(tmp) / "stats.json"
        cmd = [mpiexec, "-n", str(ranks), sys.executable, "-m", "vfray", "render", *sc["args"],
               "--distribute", mode, "--repeat", str(repeat), "--stats", str(stats), "--quiet",
               "-o", str(pathlib.Path(tmp) / "frame.exr")]
        env = {**os.environ, **thread_env(threads)}
        before, t0 = loadavg(), time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
        wall, after = time.perf_counter() - t0, loadavg()
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise UsageError(f"{sc['key']} {mode} -n {ranks} failed: {tail[0]}", " ".join(cmd))
        import json

        raw = json.loads(stats.read_text())
    return {"dataset": sc["key"], "mode": mode, "ranks": ranks, "threads_per_rank": threads,
            "load_before": before, "load_after": after, "wall_s": wall,
            "stats": {k: raw[k] for k in KEEP if k in raw}}


def derived(cases: list[dict]) -> list[dict]:
    """Per case: total and traverse medians, speedup and efficiency against one process (image mode's 1-rank
    case: data mode refuses one rank),
    rays/s and cell steps/s per frame, segments per ray, the cell-step imbalance of the ranks."""
    img1 = {c["dataset"]: c["stats"]["timings_s"]["total"] for c in cases if c["ranks"] == 1 and c["mode"] == "image"}
    rows = []
    for c in cases:
        st, n = c["stats"], c["ranks"]
        total, trav = st["timings_s"]["total"], st["timings_s"]["traverse"]
        t1 = img1.get(c["dataset"])
        steps = [d["cell_steps"] for d in st.get("devices", [])] or [st["cell_steps"]]
        rows.append({
            "dataset": c["dataset"], "mode": c["mode"], "ranks": n, "device": st["device"],
            "total_s": total, "traverse_s": trav,
            "speedup": t1 / total if t1 else None, "efficiency": t1 / total / n if t1 else None,
            "rays_per_s": st["rays"] / total, "steps_per_s": st["cell_steps"] / total,
            "rays": st["rays"], "segments": st["segments"], "cell_steps": st["cell_steps"],
            "segments_per_ray": st["segments"] / max(st["rays"], 1),
            "step_imbalance": max(steps) / (sum(steps) / len(steps)) if sum(steps) else 1.0,
            "load": [c["load_before"][0], c["load_after"][0]],
        })
    return rows


def table(doc: dict) -> str:
    """The markdown table of the measured cases."""
    rows = derived(doc["cases"])
    dev = sorted({r["device"] for r in rows})
    lines = [f"Measured {doc['date']} on {', '.join(dev)}, vfray `{doc['commit']}`, {doc['size']}², "
             f"view `{doc['view']}` (each dataset's own unless paper-z), the study's pinned TF, "
             f"medians of --repeat {doc['repeat']} after a warm-up, "
             f"{doc.get('thread_method') or 'POCL_MAX_PTHREAD_COUNT=' + str(doc['threads'])} per rank. "
             f"Speedup and efficiency: against the 1-rank frame (image mode: `--distribute data` "
             f"refuses one rank, and one rank is one process's render). Load: 1-minute load average "
             f"before → after the case "
             f"(series: {doc['load_series'][0][0]:.2f} → {doc['load_series'][1][0]:.2f}).", "",
             "| dataset | mode | ranks | frame s | traverse s | speedup | efficiency | rays/s | "
             "cell steps/s | segments/ray | step imbalance | load |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        lines.append(f"| {r['dataset']} | {r['mode']} | {r['ranks']} | {r['total_s']:.3f} | {r['traverse_s']:.3f} | "
                     f"{r['speedup']:.2f} | {r['efficiency']:.2f} | "
                     f"{r['rays_per_s'] / 1e3:.0f} K | {r['steps_per_s'] / 1e6:.2f} M | {r['segments_per_ray']:.3f} | "
                     f"{r['step_imbalance']:.2f} | {r['load'][0]:.2f} → {r['load'][1]:.2f} |")
    return "\n".join(lines) + "\n"


def rank_method(threads: int) -> str:
    """How the ranks' device (`vfray render`'s default, opened here the same way) is limited to THREADS."""
    from ..device import find_device

    return thread_method(find_device(), threads)


def write_text(path: pathlib.Path, text: str) -> None:
    with atomic_path(path) as tmp:
        pathlib.Path(tmp).write_text(text)


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             cwd=pathlib.Path(__file__).resolve().parent, timeout=10)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="scripts/scaling", description=__doc__.split("\n\n")[0])
    p.add_argument("-o", "--out", default="docs/results/scaling", help="output folder (default %(default)s)")
    p.add_argument("--datasets", default=",".join(DATASETS))
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--ranks", default="1,2")
    p.add_argument("--modes", default="image,data")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--threads", type=int, default=1, help="CPU runtime threads per rank")
    p.add_argument("--view", default="default", choices=sorted(registry.VIEWS))
    p.add_argument("--mpiexec", default=os.environ.get("VFRAY_MPIEXEC") or shutil.which(
        "mpiexec", path=os.path.dirname(sys.executable)) or shutil.which("mpiexec"))
    p.add_argument("--timeout", type=float, default=600.0, help="seconds per case")
    p.add_argument("--model", action="store_true", help="only remake table.md and model.md from OUT/scaling.json")
    return p.parse_args(argv)


def main(argv=None) -> int:
    a = parse_args(argv)
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    raw = out / "scaling.json"
    if a.model:
        import json

        if not raw.is_file():
            raise UsageError(f"no measurements: {raw} not found", "run scripts/scaling without --model first")
        doc = json.loads(raw.read_text())
    else:
        if not a.mpiexec:
            raise UsageError("mpiexec not found", "pip install 'vfray[mpi]', or --mpiexec PATH")
        keys = [k for k in a.datasets.split(",") if k]
        scenes = [scene(k, a.view, a.size, out) for k in keys]
        cases, series = [], [loadavg()]
        for sc in scenes:
            for mode in a.modes.split(","):
                for n in (int(x) for x in a.ranks.split(",")):
                    if mode == "data" and n == 1:
                        continue   # data mode needs 2 ranks or more; one rank is image mode's case
                    c = run_case(a.mpiexec, sc, mode, n, a.repeat, a.threads, a.timeout)
                    print(f"{sc['key']:10s} {mode:5s} -n {n}: frame {c['stats']['timings_s']['total']:.3f} s, "
                          f"load {c['load_before'][0]:.2f} -> {c['load_after'][0]:.2f}", flush=True)
                    cases.append(c)
        series.append(loadavg())
        doc = {"date": time.strftime("%Y-%m-%d"), "commit": _commit(), "size": a.size, "view": a.view,
               "repeat": a.repeat, "threads": a.threads,
               "thread_method": rank_method(a.threads), "mpiexec": a.mpiexec, "load_series": series,
               "scenes": [{k: v for k, v in s.items() if k != "args"} | {"args": s["args"]} for s in scenes],
               "cases": cases}
        write_json(raw, doc)
    write_text(out / "table.md", table(doc))
    from . import scaling_model

    write_text(out / "model.md", scaling_model.report(doc))
    print(f"wrote {out / 'table.md'} and {out / 'model.md'}")
    return 0


if __name__ == "__main__":
    from ..errors import VfrayError

    try:
        sys.exit(main())
    except VfrayError as exc:
        print(f"vfray: {exc}", file=sys.stderr)
        sys.exit(2)
