"""The device's statistics slots (mirrors cl/vf_stats.h, checked by a test) and summaries of per-work-unit work."""

from __future__ import annotations

import collections
import time

import numpy as np

# Slots of the int32 stats array every traversal and the compositing pass write with atomics.
LOST, BOUND, OVERFLOW, MISSING, REJECTED = range(5)
NSTATS = 8
NAMES = {"VF_STAT_LOST": LOST, "VF_STAT_BOUND": BOUND, "VF_STAT_OVERFLOW": OVERFLOW,
         "VF_STAT_MISSING": MISSING, "VF_STAT_REJECTED": REJECTED, "VF_NSTATS": NSTATS}


def lost_detail(dev_stats) -> dict:
    """Every way a ray can fail to be integrated in full (each must stay 0), and the host-list rejects."""
    s = [int(x) for x in dev_stats]
    return {"step_bound": s[BOUND], "no_exit": s[LOST], "untraced": s[MISSING], "overflow": s[OVERFLOW],
            "rejected": s[REJECTED]}


def lost_rays(dev_stats) -> int:
    """Rays not integrated in full: the sum of lost_detail without the (harmless) host-list rejects."""
    d = lost_detail(dev_stats)
    return d["step_bound"] + d["no_exit"] + d["untraced"] + d["overflow"]


def summarize(values) -> dict:
    """min / mean / max / count of per-work-unit work, so load imbalance is visible."""
    v = np.asarray(values)
    if v.size == 0:
        return {"min": 0, "mean": 0.0, "max": 0, "count": 0, "imbalance": 0.0}
    mean = float(v.mean())
    return {"min": int(v.min()), "mean": mean, "max": int(v.max()), "count": int(v.size),
            "imbalance": float(v.max() / mean) if mean > 0 else 0.0}


# Scheduler figures that describe the configuration (the same in every band), and ratios recomputed from sums.
_SAME = frozenset({"tiles", "pixlist_size", "work_unit", "packet"})
_RATIOS = {"cache_hit_rate": ("cache_hits", ("cache_hits", "cache_misses")),
           "overlap": ("host_hidden_s", ("host_s",))}


def merge_summaries(parts: list[dict]) -> dict:
    """One `summarize` of the union of the work units summarised by PARTS."""
    parts = [p for p in parts if p["count"]]
    if not parts:
        return summarize([])
    count = sum(p["count"] for p in parts)
    mean = sum(p["mean"] * p["count"] for p in parts) / count
    hi = max(p["max"] for p in parts)
    return {"min": min(p["min"] for p in parts), "mean": mean, "max": hi, "count": count,
            "imbalance": float(hi / mean) if mean > 0 else 0.0}


def merge_scheduler_stats(parts: list[dict]) -> dict:
    """The frame's scheduler figures from its bands' (vfray.blocks): counts and seconds summed, the
    configuration kept, work summaries merged, ratios recomputed.  One band's are returned as they are."""
    if len(parts) == 1:
        return dict(parts[0])
    out: dict = {}
    for part in parts:
        for k, v in part.items():
            if k == "work_per_item":
                out.setdefault(k, []).append(v)
            elif k not in out:
                out[k] = v
            elif k not in _SAME and isinstance(v, (int, float)) and not isinstance(v, bool):
                out[k] += v
    if "work_per_item" in out:  # {name: summary} per band
        per = out["work_per_item"]
        out["work_per_item"] = {name: merge_summaries([d[name] for d in per if name in d]) for name in per[0]}
    for k, (num, dens) in _RATIOS.items():
        if k in out:
            den = sum(out.get(d, 0) for d in dens)
            out[k] = out.get(num, 0) / den if den else 0.0
    return out


def frame_statistics(plan, bands: list, splits: int, dev_stats) -> dict:
    """The frame's `--stats` (vfray.pipeline: PLAN, its BANDS): counts, per-stage times, device times, lost
    rays, the scheduler's figures, summed over the bands (SPLITS: bands scanned again smaller, their first
    scan's time in `scan`)."""
    sched_stats = merge_scheduler_stats([b.sched_stats for b in bands])
    cell_steps = int(sched_stats.pop("cell_steps", 0))
    rays = sum(b.scan.rays for b in bands)
    timings = {"visible_faces": plan.visible_s}
    for k in ("scan", "traverse", "composite", "readback"):
        timings[k] = sum(b.timings.get(k, 0.0) for b in bands)
    timings.update(build=plan.build_s, total=time.perf_counter() - plan.t0)
    device_s, launches = plan.launcher.device_seconds(), collections.Counter(plan.launcher.counts)
    for b in bands:
        for k, v in b.device_s.items():
            device_s[k] = device_s.get(k, 0.0) + v
        launches.update(b.launches)
    tr = timings["traverse"]
    return {
        "width": plan.camera.width, "height": plan.camera.height,
        "rays": rays,
        "segments": sum(b.scan.n_frags for b in bands),
        "cell_steps": cell_steps,
        "steps_per_s": cell_steps / tr if tr > 0 else 0.0,
        "rays_per_s": rays / tr if tr > 0 else 0.0,
        "lost_rays": lost_rays(dev_stats),
        "lost_detail": lost_detail(dev_stats),
        "visible_faces": len(plan.visible),
        "max_depth_complexity": max((b.scan.max_depth for b in bands), default=0),
        "bands": len(bands),
        "band_rows": [b.rows for b in bands],
        "band_splits": splits,
        "max_memory": plan.planner.budget.total,
        "memory_held": plan.planner.budget.held + plan.planner.budget.fixed,  # before the bands
        "timings_s": timings,
        "device_s": device_s,
        "launches": dict(launches),
        "scheduler_stats": sched_stats,
    }


def frame_work(bands: list):
    """The frame's work (a schedulers.Work): every band's work units in band order (BANDS: at least one)."""
    works = [b.work for b in bands if b.work.launches or len(b.work.cell_steps)]
    if not works:
        return bands[0].work   # nothing traced: the first band's empty record
    extras = merge_scheduler_stats([w.extras for w in works])
    return type(works[0])(works[0].unit, np.concatenate([w.cell_steps for w in works]),
                np.concatenate([w.pixels for w in works]), sum(w.launches for w in works), extras)
