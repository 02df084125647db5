"""The device's statistics slots (mirrors cl/vf_stats.h, checked by a test) and summaries of per-work-unit work."""

from __future__ import annotations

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
