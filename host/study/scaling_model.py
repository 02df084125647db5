"""The cost model of docs/scaling.md: fitted on the measured 1-rank frames of scripts/scaling, checked on the
measured 2-rank frames, then extrapolated to 1-256 GPUs for a 100M- and a 1B-tet mesh at 4096².

A frame of S cell steps over P pixels (R of them hit the mesh, F visible faces) on one device costs
    T1 = a·S + b·P                                     (a: s per cell step, b: s per pixel; least squares)
Image mode, N ranks, B(N) image blocks (vfray.parallel.distribute.blocks_of: 4 per rank, at least 16 rows):
    T = t_f + (a·S + b·P)·g(N)/N + 16·P·(N-1)/N / BW + lat·B(N)
        t_f: each rank finds the frame's visible faces itself (measured, not divided);
        g(N) = ceil(B/N)/(B/N)·(1 + GAMMA·N/(2B)): whole blocks, and half a block of tail (GAMMA: a block's
        cost spread, assumed); the rows go to rank 0 as float32 RGBA (16 B/pixel).
Data mode, N ranks (parts of T/N tets by recursive coordinate bisection):
    T = t_f·N^(-2/3) + a·S·imb/N + b·P + c·seg(N)/N + 32·seg(N)/N·(N-1)/N / BW + lat·B(N)·(N-1)/N
        + 16·P·(N-1)/N / BW
        every rank scans and reads back the whole frame's pixels (b·P is not divided); seg(N) = seg(1)·d(N)
        fragments, d(N) = 1 + (d2 - 1)·(N^(1/3) - 1)/(2^(1/3) - 1) (a ray crosses ~N^(1/3) parts; d2: the
        2-rank segments over the 1-rank ones); each fragment is 32 B on the wire (pixel int64, depth, face,
        RGBA float32) and costs c to sort and composite in NumPy on its owner (fitted on the 2-rank data
        frames); imb: the ranks' cell-step imbalance (RCB balances tets, not steps; measured at 2 ranks, held
        constant).
"""

from __future__ import annotations

import math

import numpy as np

from ..parallel.distribute import blocks_of

GAMMA = 0.5          # a block's cost spread around the mean (assumed)
LOCAL_BW = 5e9       # B/s between two ranks on one machine (shared memory; assumed)
LOCAL_LAT = 2e-6     # s per message on one machine (assumed)
NET_BW = 25e9        # B/s per GPU node link: 200 Gb/s InfiniBand HDR (assumed)
NET_LAT = 2e-6       # s per message (assumed)
PCIE_BW = 25e9       # B/s device to host readback (PCIe 4 x16, assumed)
FRAG_WIRE = 32       # B per fragment sent: pixel index int64, depth f32, face i32, RGBA f32
FRAG_DEVICE = 24     # B per fragment on the device: RGBA + depth (f32), face (i32)
PIXEL_DEVICE = 12    # B per pixel on the device in data mode: count, offset, fill (i32)
MODERN_X = 10.0      # the assumed modern GPU's cell-step rate over the GTX 480's (H100: 19x its DRAM bandwidth)
GPUS = (1, 2, 4, 8, 16, 32, 64, 128, 256)
MESHES = (("100M tets", 1e8), ("1B tets", 1e9))
GPU_MEMORY = (("GTX 480", 1.5e9), ("24 GB", 24e9), ("H100 80 GB", 80e9))
# The paper's GTX 480 frames at 4096² (Table 2, VFRay-CPU-GPU): Blunt Fin, Oxygen Post, Delta Wing (combustor)
PAPER_4096 = {"blunt_fin": 0.58, "lox_post": 1.80, "combustor": 1.44}


def _cases(doc):
    return {(c["dataset"], c["mode"], c["ranks"]): c["stats"] for c in doc["cases"]}


def fit(doc) -> dict:
    """The model's parameters from the measured frames (see the module's docstring)."""
    cases = _cases(doc)
    one = {d: st for (d, m, n), st in cases.items() if m == "image" and n == 1}
    keys = sorted(one)
    A = np.array([[one[d]["cell_steps"], one[d]["width"] * one[d]["height"]] for d in keys], float)
    y = np.array([one[d]["timings_s"]["total"] for d in keys])
    (a, b), *_ = np.linalg.lstsq(A, y, rcond=None)
    per = {}
    for d in keys:
        st = one[d]
        t = st["timings_s"]
        two = cases.get((d, "data", 2))
        steps = [x["cell_steps"] for x in two["devices"]] if two else [1]
        per[d] = {"S": st["cell_steps"], "P": st["width"] * st["height"], "R": st["rays"],
                  "F": st["visible_faces"], "t_f": t.get("visible_faces", 0.0),
                  "tets": sum(x.get("tets", 0) for x in two["devices"]) if two else None,
                  "seg1": st["segments"], "d2": two["segments"] / max(st["segments"], 1) if two else 1.0,
                  "imb": max(steps) / np.mean(steps) if two else 1.0,
                  "bytes_per_tet": st.get("device_mesh_bytes_per_tet")}
    # every measured frame has the same P, so b is the 512² frame's intercept as much as a cost per pixel
    p = {"a": float(a), "b": float(b), "per": per, "bw": LOCAL_BW, "lat": LOCAL_LAT, "c": 0.0}
    # c: s per fragment sorted and composited, from the 2-rank data frames (the rest predicted)
    num = den = 0.0
    for d in keys:
        two = cases.get((d, "data", 2))
        if two:
            q = dict(per[d], d2=per[d]["d2"])
            rest = predict_data(p, q, 2, seg=two["segments"], c=0.0)
            x = two["segments"] / 2
            num += x * (two["timings_s"]["total"] - rest)
            den += x * x
    p["c"] = max(num / den, 0.0) if den else 0.0
    return p


def _g(n: int, height: int) -> tuple[float, int]:
    B = len(blocks_of(height, n))
    return math.ceil(B / n) / (B / n) * (1 + GAMMA * n / (2 * B)), B


def predict_image(p, q, n, height=None) -> float:
    """Image mode's frame time on N ranks for scene Q (S, P, t_f …) and parameters P (a, b, bw, lat)."""
    height = height or int(round(math.sqrt(q["P"])))
    g, B = _g(n, height)
    gather = 16 * q["P"] * (n - 1) / n / p["bw"] + p["lat"] * B if n > 1 else 0.0
    return q["t_f"] + (p["a"] * q["S"] + p["b"] * q["P"]) * g / n + gather


def segments(q, n) -> float:
    return q.get("seg1", q["R"]) * (1 + (q["d2"] - 1) * (n ** (1 / 3) - 1) / (2 ** (1 / 3) - 1))


def predict_data(p, q, n, height=None, seg=None, c=None) -> float:
    """Data mode's frame time on N ranks (N ≥ 2)."""
    height = height or int(round(math.sqrt(q["P"])))
    B = len(blocks_of(height, n))
    seg = segments(q, n) if seg is None else seg
    c = p["c"] if c is None else c
    readback = (PIXEL_DEVICE * q["P"] + FRAG_DEVICE * seg / n) / p.get("pcie", float("inf"))
    exchange = FRAG_WIRE * seg / n * (n - 1) / n / p["bw"] + p["lat"] * B * (n - 1) / n
    rows = 16 * q["P"] * (n - 1) / n / p["bw"]
    return (q["t_f"] * n ** (-2 / 3) + p["a"] * q["S"] * q["imb"] / n + p["b"] * q["P"] + c * seg / n
            + readback + exchange + rows)


def check(doc, p) -> list[dict]:
    """Predicted against measured for every measured case."""
    out = []
    for (d, m, n), st in sorted(_cases(doc).items()):
        q = p["per"][d]
        pred = predict_image(p, q, n) if m == "image" else predict_data(p, q, n)
        meas = st["timings_s"]["total"]
        out.append({"dataset": d, "mode": m, "ranks": n, "measured": meas, "predicted": pred,
                    "error": pred / meas - 1})
    return out


def gpu_rate(doc) -> dict:
    """The GTX 480's effective cell steps per second per dataset: our 512² step count × 64 (4096² has 64 times
    the rays, the same steps per ray) over the paper's 4096² frame (Table 2, VFRay-CPU-GPU)."""
    one = {d: st for (d, m, n), st in _cases(doc).items() if m == "image" and n == 1}
    return {d: one[d]["cell_steps"] * (4096 ** 2 / (one[d]["width"] * one[d]["height"])) / t
            for d, t in PAPER_4096.items() if d in one}


def big_scene(p, tets: float, size: int = 4096) -> dict:
    """A mesh of TETS tets at SIZE², shaped like the measured datasets: steps per hit ray k·T^(1/3), visible faces
    φ·T^(2/3), coverage and d2 their means."""
    per = p["per"].values()
    k = np.mean([q["S"] / q["R"] / q_tets(q) ** (1 / 3) for q in per])
    phi = np.mean([q["F"] / q_tets(q) ** (2 / 3) for q in per])
    cover = np.mean([q["R"] / q["P"] for q in per])
    tf_face = np.mean([q["t_f"] / q["F"] for q in per])
    P = size * size
    R = cover * P
    return {"S": R * k * tets ** (1 / 3), "P": P, "R": R, "F": phi * tets ** (2 / 3), "tf_face": tf_face,
            "d2": float(np.mean([q["d2"] for q in per])), "imb": float(np.mean([q["imb"] for q in per])),
            "k": k, "phi": phi, "cover": cover}


def q_tets(q) -> float:
    return q["tets"] or 1.0


def gpu_params(p, doc) -> dict:
    """The parameters of the assumed modern GPU: MODERN_X times the GTX 480's mean effective rate; the per-pixel
    and per-face costs scaled from the CPU by the same ratio; the network of NET_BW, NET_LAT."""
    rates = gpu_rate(doc)
    gtx = float(np.mean(list(rates.values())))
    a = 1.0 / (MODERN_X * gtx)
    s = a / p["a"]
    return {**p, "a": a, "b": p["b"] * s, "c": p["c"] * s, "scale": s, "bw": NET_BW, "lat": NET_LAT,
            "pcie": PCIE_BW, "gtx_rate": gtx}


def strong(doc, p=None) -> list[dict]:
    """Predicted strong scaling, both modes, 1-256 GPUs, each mesh of MESHES at 4096²."""
    p = p or fit(doc)
    g = gpu_params(p, doc)
    bpt = float(np.mean([q["bytes_per_tet"] for q in p["per"].values() if q["bytes_per_tet"]]))
    rows = []
    for label, tets in MESHES:
        sc = big_scene(p, tets)
        q = {**sc, "t_f": sc["tf_face"] * g["scale"] * sc["F"]}
        t1 = predict_image(g, q, 1, 4096)
        for n in GPUS:
            ti = predict_image(g, q, n, 4096)
            td = predict_data(g, q, n, 4096) if n > 1 else None
            seg = segments(q, n)
            rows.append({"mesh": label, "tets": tets, "gpus": n, "image_s": ti, "image_eff": t1 / ti / n,
                         "data_s": td, "data_eff": t1 / td / n if td else None,
                         "mesh_bytes_per_gpu_image": bpt * tets, "mesh_bytes_per_gpu_data": bpt * tets / n,
                         "frag_bytes_per_gpu": FRAG_DEVICE * seg / n + PIXEL_DEVICE * q["P"],
                         "exchange_bytes_per_rank": FRAG_WIRE * seg / n * (n - 1) / n,
                         "segments_per_ray": seg / q["R"]})
    return rows


def report(doc) -> str:
    """model.md: the fitted parameters, the check on the measured frames, the strong-scaling tables."""
    p = fit(doc)
    g = gpu_params(p, doc)
    bpt = float(np.mean([q["bytes_per_tet"] for q in p["per"].values() if q["bytes_per_tet"]]))
    L = ["# Cost model (generated by `scripts/scaling --model`; the model: docs/scaling.md)", "",
         "## Fitted on the measured 1-rank frames (PoCL, one thread)", "",
         f"* a = {p['a'] * 1e9:.1f} ns per cell step, b = {p['b'] * 1e9:.0f} ns per pixel (least squares over "
         f"{len(p['per'])} datasets); c = {p['c'] * 1e9:.0f} ns per fragment (sort + composite + send, fitted on the "
         f"2-rank data frames); local link {LOCAL_BW / 1e9:.0f} GB/s, {LOCAL_LAT * 1e6:.0f} µs (assumed)", ""]
    L += ["| dataset | S cell steps | P pixels | R rays | F visible faces | t_f s | d(2) segments 2/1 rank | "
          "step imbalance (data, 2) | device B/tet |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for d, q in sorted(p["per"].items()):
        L.append(f"| {d} | {q['S']:,} | {q['P']:,} | {q['R']:,} | {q['F']:,} | {q['t_f']:.4f} | {q['d2']:.3f} | "
                 f"{q['imb']:.2f} | {q['bytes_per_tet']:.1f} |")
    L += ["", "## Predicted against measured", "", "| dataset | mode | ranks | measured s | predicted s | error |",
          "|---|---|---:|---:|---:|---:|"]
    for r in check(doc, p):
        L.append(f"| {r['dataset']} | {r['mode']} | {r['ranks']} | {r['measured']:.3f} | {r['predicted']:.3f} | "
                 f"{r['error']:+.0%} |")
    rates = gpu_rate(doc)
    sc = big_scene(p, 1e8)
    L += ["", "## Extrapolated: 1-256 GPUs at 4096²", "",
          "GTX 480 effective rate (our 512² steps × 64 over the paper's Table 2 4096² frames): "
          + ", ".join(f"{d} {r / 1e9:.2f} G steps/s" for d, r in rates.items())
          + f"; mean {g['gtx_rate'] / 1e9:.2f} G. Assumed modern GPU: {MODERN_X:.0f}× that, "
          f"{1 / g['a'] / 1e9:.1f} G steps/s; b, c and t_f scaled from the CPU by the same ratio "
          f"({g['scale']:.2e}). Network {NET_BW / 1e9:.0f} GB/s, {NET_LAT * 1e6:.0f} µs per message; "
          f"readback {PCIE_BW / 1e9:.0f} GB/s. Meshes shaped like the measured ones: steps per hit ray "
          f"{sc['k']:.2f}·T^(1/3), visible faces {sc['phi']:.2f}·T^(2/3), coverage {sc['cover']:.2f}, "
          f"d(2) {sc['d2']:.3f}, imbalance {sc['imb']:.2f}; device memory {bpt:.1f} B/tet (`vfray info`).", ""]
    rows = strong(doc, p)
    for label, tets in MESHES:
        big = big_scene(p, tets)
        mem = bpt * tets
        fits = ", ".join(f"{name}: {'fits' if mem <= 0.8 * m else f'needs data mode on ≥ {need(mem, m)} GPUs'}"
                         for name, m in GPU_MEMORY)
        L += [f"### {label} ({big['S'] / 1e9:.1f} G cell steps, {big['F'] / 1e6:.1f} M visible faces; mesh "
              f"{mem / 1e9:.1f} GB on the device: {fits})", "",
              "| GPUs | image s | image eff. | data s | data eff. | mesh GB/GPU (data) | fragment GB/GPU | "
              "exchange MB/rank | segments/ray |", "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in rows:
            if r["mesh"] != label:
                continue
            ds = f"{r['data_s']:.3f}" if r["data_s"] else "–"
            de = f"{r['data_eff']:.2f}" if r["data_eff"] else "–"
            L.append(f"| {r['gpus']} | {r['image_s']:.3f} | {r['image_eff']:.2f} | {ds} | {de} | "
                     f"{r['mesh_bytes_per_gpu_data'] / 1e9:.2f} | {r['frag_bytes_per_gpu'] / 1e9:.2f} | "
                     f"{r['exchange_bytes_per_rank'] / 1e6:.0f} | {r['segments_per_ray']:.2f} |")
        L.append("")
    return "\n".join(L)


def need(mem: float, per_gpu: float) -> int:
    """The smallest power of two of GPUs holding MEM in 80 % of PER_GPU each."""
    n = 1
    while mem / n > 0.8 * per_gpu:
        n *= 2
    return n
