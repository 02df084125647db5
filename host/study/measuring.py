"""Measuring one configuration: build, warm up, timed renders, and the figures of its record."""

from __future__ import annotations

import dataclasses
import functools
import os
import pathlib
import statistics
import time

import numpy as np

from .. import datasets as registry

CONTENDED_CPU = 0.25        # other processes using more CPU-seconds per second than this spoil a timing


@dataclasses.dataclass(frozen=True)
class Config:
    """One configuration of the study: a scheduler and its parameters (the face-buffer cache among them), and
    the kernels' precision (vfray.precision).

    Built from `schedulers.configurations`, so a parameter with `study` values in a scheduler's table
    is swept here without the study knowing it; the label is the scheduler's own (`tile+hash[sets=2]`),
    with `@double` for float64 kernels."""

    scheduler: str
    params: tuple = ()  # ((name, value), ...) sorted by name: hashable, one spelling per configuration
    precision: str = "single"

    @classmethod
    def of(cls, scheduler: str, params: dict | None = None, precision: str = "single") -> Config:
        return cls(scheduler, tuple(sorted((params or {}).items())), precision)

    @property
    def options(self) -> dict:
        return dict(self.params)

    @property
    def cache(self) -> str:
        return self.create().params["face_cache"]

    @functools.cached_property
    def label(self) -> str:
        return self.create().label() + ("" if self.precision == "single" else f"@{self.precision}")

    def create(self):
        from vfray.schedulers import create

        return create(self.scheduler, **self.options)


HIST_EDGES = np.concatenate([[0.0], np.logspace(-3, 3, 49)])  # work / mean; the first bin holds idle units


def work_histogram(values) -> dict | None:
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0 or not v.mean() > 0:
        return None
    counts, _ = np.histogram(np.clip(v / v.mean(), 0, HIST_EDGES[-1]), bins=HIST_EDGES)
    return {"edges_over_mean": HIST_EDGES.tolist(), "counts": counts.tolist(), "units": int(v.size)}


def _spread(values) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "all": list(values)}


def peak_device_bytes(renderer) -> int:
    """Mesh buffers + every pooled frame buffer the renderer holds (the schedulers' lists are pooled too).

    The pool only grows, so after a configuration it holds the largest frame's buffers;
    per-frame buffers under 1 KiB (camera, TF, counters) are not counted."""
    return renderer.device_bytes()


def _host_busy_s() -> float | None:
    """CPU-seconds all processes have used (from /proc/stat); None off Linux."""
    try:
        f = pathlib.Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]
        user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in f[:8])
        return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def measure(renderer, camera, tf, cfg: Config, repeat: int, want_image: bool = False) -> tuple[dict, np.ndarray | None]:
    """Build, warm up once, then REPEAT timed renders of one configuration; return (record, image)."""
    sched = cfg.create()
    build_s = renderer.warm_build(sched)
    warm = renderer.render(camera, tf, sched)
    work = warm.work.cell_steps  # per work unit, for the imbalance histogram
    runs, cpu, wall = [], 0.0, 0.0
    busy0, own0 = _host_busy_s(), sum(os.times()[:2])
    for _ in range(max(1, repeat)):
        c0, w0 = time.process_time(), time.perf_counter()
        res = renderer.render(camera, tf, sched)
        cpu += time.process_time() - c0
        wall += time.perf_counter() - w0
        runs.append(res.stats)
    busy1, own1 = _host_busy_s(), sum(os.times()[:2])
    # CPU the rest of the machine took while we timed: a shared machine makes timings noisy
    others = max(0.0, (busy1 - busy0) - (own1 - own0)) / wall if busy0 is not None and wall > 0 else None
    last = runs[-1]
    tr = _spread([r["timings_s"]["traverse"] for r in runs])
    tot = _spread([r["timings_s"]["total"] for r in runs])
    ss = last["scheduler_stats"]
    wpi = ss.get("work_per_item", {})
    steps = wpi.get("cell_steps", {})
    pix = wpi.get("pixels", {})
    n_tets = int(renderer.mesh.tets.shape[0])
    rec = {
        "scheduler": cfg.scheduler, "cache": cfg.cache, "label": cfg.label, "params": sched.params,
        "precision": cfg.precision,
        "width": camera.width, "height": camera.height, "size": camera.width,
        "compute_units": renderer.device.compute_units, "repeat": len(runs),
        "build_s": build_s,
        "traverse_median_s": tr["median"], "traverse_min_s": tr["min"], "traverse_max_s": tr["max"],
        "traverse_all_s": tr["all"],
        "total_median_s": tot["median"], "total_min_s": tot["min"], "total_max_s": tot["max"],
        "total_all_s": tot["all"],
        "stage_median_s": {k: statistics.median(r["timings_s"][k] for r in runs)
                           for k in ("visible_faces", "scan", "traverse", "composite", "readback")},
        "device_traverse_median_s": statistics.median(r["device_s"].get("traverse", 0.0) for r in runs),
        "rays": last["rays"], "segments": last["segments"], "cell_steps": last["cell_steps"],
        "rays_per_s": last["rays"] / tr["median"] if tr["median"] > 0 else 0.0,
        "steps_per_s": last["cell_steps"] / tr["median"] if tr["median"] > 0 else 0.0,
        "visible_faces": last["visible_faces"], "max_depth_complexity": last["max_depth_complexity"],
        "launches": ss.get("launches", 0),
        "work_unit": ss.get("work_unit", ""),
        "imbalance": steps.get("imbalance", 0.0),
        "work_min": steps.get("min", 0), "work_mean": steps.get("mean", 0.0), "work_max": steps.get("max", 0),
        "work_units": steps.get("count", 0),
        "pixels_imbalance": pix.get("imbalance", 0.0),
        "work_histogram": work_histogram(work),
        "cache_hits": ss.get("cache_hits"), "cache_misses": ss.get("cache_misses"),
        "cache_hit_rate": ss.get("cache_hit_rate"),
        "overlap": ss.get("overlap"), "host_s": ss.get("host_s"), "host_hidden_s": ss.get("host_hidden_s"),
        "tile_sets": ss.get("sets"), "tiles": ss.get("tiles"),
        "device_mesh_bytes": int(renderer.device_mesh_bytes),
        "bytes_per_tet": renderer.device_mesh_bytes / max(n_tets, 1),
        "peak_device_bytes": peak_device_bytes(renderer),
        "lost_rays": last["lost_rays"], "lost_detail": last["lost_detail"],
        "cpu_util": cpu / wall if wall > 0 else 0.0,
        "others_cpu": others, "contended": bool(others is not None and others > CONTENDED_CPU),
    }
    return rec, (res.image if want_image else None)


def load_dataset(ds: registry.Dataset, paths: dict, precision: str = "single"):
    """(TetMesh, seconds): the load (from PATHS, or generated) and preprocessing for PRECISION, timed apart
    from rendering."""
    t0 = time.perf_counter()
    mesh = registry.load_prepared(dataclasses.replace(ds, **paths), precision=precision)
    return mesh, time.perf_counter() - t0
