"""Table 3's sequential baseline: the best configuration on one compute unit (device fission, else the CPU
runtime limited to one thread in a child process: vfray.study.threads), each paired with a re-timing on the
whole device."""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import subprocess
import sys
import time

from .. import datasets as registry
from ..errors import DeviceError
from ..output import _json_default
from . import measuring
from . import threads as thread_control
from .measuring import Config, load_dataset
from .pinned import pinned_tf
from .results import Results

HONEST_CPU_UTIL = 1.3       # a 1-CU CPU run using more CPU-seconds per second than this is not sequential


def _thread_ticks() -> dict | None:
    """CPU clock ticks (user + system) of each thread of this process, the main one included (Intel's CPU
    runtime runs work-groups on the thread that waits for them too); None off Linux."""
    out = {}
    try:
        for task in pathlib.Path("/proc/self/task").iterdir():
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
            out[task.name] = int(fields[11]) + int(fields[12])
    except (OSError, ValueError, IndexError):
        return None
    return out


def busy_threads(renderer, camera, tf, cfg: Config, min_ticks: int = 20, max_s: float = 2.0) -> int | None:
    """How many device threads really work while RENDERER renders (repeats until one has MIN_TICKS of CPU).

    A sub-device of one compute unit is sequential only if one thread does the kernels' work;
    PoCL's pthread driver accepts the partition and still runs its whole thread pool; on Intel's CPU runtime
    a worker and the waiting main thread both do work for a 1-CU sub-device.
    None: not measurable (no /proc, or too little device work to tell)."""
    sched = cfg.create()
    renderer.warm_build(sched)
    renderer.render(camera, tf, sched)
    before = _thread_ticks()
    if before is None:
        return None
    t0 = time.perf_counter()
    while True:
        renderer.render(camera, tf, sched)
        after = _thread_ticks() or {}
        delta = [after[t] - before.get(t, 0) for t in after]
        top = max(delta, default=0)
        if top >= min_ticks or time.perf_counter() - t0 > max_s:
            break
    if top < 3:
        return None
    return sum(1 for d in delta if d >= 0.2 * top)


def best_label(results: Results, dataset: str, size: int, labels: list[str]) -> str | None:
    cands = [results.find(dataset, size, lab) for lab in labels]
    cands = [c for c in cands if c is not None and not c["lost_rays"]]
    return min(cands, key=lambda c: c["traverse_median_s"])["label"] if cands else None


def baseline_in_subprocess(job: dict, out: pathlib.Path) -> list[dict]:
    """Run the 1-CU measurements in a child process with every known CPU runtime limited to one thread."""
    jobfile = out / f".baseline-{job['dataset']['key']}.json"
    recfile = out / f".baseline-{job['dataset']['key']}.jsonl"
    jobfile.write_text(json.dumps(job))
    recfile.unlink(missing_ok=True)
    env = dict(os.environ, **thread_control.thread_env(1))
    try:
        r = subprocess.run([sys.executable, "-m", "vfray", "compare", "--baseline-worker", str(jobfile),
                            "-o", str(recfile)],
                           env=env, capture_output=True, text=True)
    finally:
        recs = [json.loads(x) for x in recfile.read_text().splitlines() if x.strip()] if recfile.exists() else []
        jobfile.unlink(missing_ok=True)
        recfile.unlink(missing_ok=True)
    if r.returncode != 0 and not recs:
        tail = (r.stderr or "").strip().splitlines()[-1:] or ["no message"]
        raise DeviceError(f"the one-thread baseline process failed: {tail[0]}", job["method"])
    return recs


def baseline_worker(jobfile: str, recfile: str) -> int:
    """Child side of baseline_in_subprocess: one dataset, the listed (size, config) pairs, one JSON line each."""
    from ..device import open_device
    from ..pipeline import Pipeline

    job = json.loads(pathlib.Path(jobfile).read_text())
    dj = job["dataset"]
    ds = registry.Dataset(**dict(dj, view=registry.view_from_dict(dj["view"])))
    mesh, _ = load_dataset(ds, {"mesh": ds.mesh, "q": ds.q, "mode": ds.mode})
    dev = open_device(job["device"])
    if dev.compute_units > 1:
        # Intel's runtime limited to one thread still reports every core: a 1-CU sub-device says what runs
        try:
            dev = open_device(job["device"], sub_units=1)
        except DeviceError:
            pass
    renderer = Pipeline(mesh, dev)
    tf = pinned_tf(mesh)
    size, sched, params = job["runs"][-1]
    threads = busy_threads(renderer, ds.view.camera(mesh.bounds, size), tf, Config.of(sched, params))
    with open(recfile, "a") as f:
        for size, sched, params in job["runs"]:
            camera = ds.view.camera(mesh.bounds, size)
            rec, _ = measuring.measure(renderer, camera, tf, Config.of(sched, params), job["repeat"])
            rec["busy_threads"] = threads
            f.write(json.dumps(rec, default=_json_default) + "\n")
            f.flush()
    return 0


class Baselines:
    """The baseline runs of one study, dataset by dataset; the method found on the first is kept for the rest."""

    def __init__(self, study):
        self.args, self.device, self.paths = study.args, study.device, study.paths
        # the baseline is float32's (the paper's Table 3); float64 configurations are not candidates
        self.configs = [c for c in study.configs if c.precision == "single"]
        self.results, self.progress, self.show, self.out = study.results, study.progress, study.show, study.out
        self.mode = None   # None (untried), "fission", "subprocess" or "unavailable"
        self._pair_renderer = (None, None)  # (dataset, the whole device's renderer) for the paired re-timings

    def run(self, ds: registry.Dataset, mesh, tf, done: set) -> None:
        """The best configuration of each size not yet measured on one compute unit, each paired (Table 3)."""
        res = self.results
        labels = [c.label for c in self.configs]
        runs = []
        for size in self.args.sizes:
            best = best_label(res, ds.key, size, labels)
            if best is None or (ds.key, size, best, "1") in done:  # the best's own 1-CU run is there
                self.progress.step()
                continue
            runs.append((size, next(c for c in self.configs if c.label == best)))
        if not runs:
            return
        method = self.mode
        if method in (None, "fission"):
            method = self.mode = self._fission(ds, mesh, tf, runs)
        if method == "subprocess":
            method = thread_control.thread_method(self.device.device, 1)
            self.show(ds.key, runs[0][0], f"1 CU ({method}, child process)")
            job = {"dataset": {**dataclasses.asdict(ds), **self.paths[ds.key]}, "device": self.args.device,
                   "method": method,
                   "repeat": self.args.repeat, "runs": [(s, c.scheduler, c.options) for s, c in runs]}
            job["dataset"]["view"] = dataclasses.asdict(ds.view)
            for rec in baseline_in_subprocess(job, self.out):
                rec = {"dataset": ds.key, "units": "1", "baseline_method": method, **rec}
                res.add(self._paired(ds, mesh, tf, rec))
                self.progress.step()
        elif method == "unavailable":
            self.progress.step(len(runs))

    def _paired(self, ds, mesh, tf, base: dict) -> dict:
        """BASE (a 1-CU record) plus the same configuration re-timed on the whole device right after it.

        Timings on a shared machine drift by tens of percent over minutes; the speedup is taken
        between two runs seconds apart, not between runs of different passes."""
        from ..pipeline import Pipeline

        if self._pair_renderer[0] != ds.key:
            self._pair_renderer = (ds.key, Pipeline(mesh, self.device))
        cfg = Config.of(base["scheduler"], base["params"])
        self.show(ds.key, base["size"], f"{cfg.label} again on all CUs (paired with 1 CU)")
        camera = ds.view.camera(mesh.bounds, base["size"])
        rec, _ = measuring.measure(self._pair_renderer[1], camera, tf, cfg, self.args.repeat)
        base["paired_traverse_median_s"] = rec["traverse_median_s"]
        base["paired_traverse_all_s"] = rec["traverse_all_s"]
        base["paired_compute_units"] = rec["compute_units"]
        base["paired_others_cpu"] = rec["others_cpu"]
        base["contended"] = bool(base.get("contended") or rec["contended"])
        return base

    def _fission(self, ds, mesh, tf, runs) -> str:
        """Try a 1-CU sub-device; keep it only if it really runs on one CPU thread (CPU time / wall time)."""
        from ..device import open_device
        from ..pipeline import Pipeline

        res = self.results
        try:
            sub = open_device(self.args.device, sub_units=1)
        except DeviceError as exc:
            res.meta["baseline_fission_note"] = str(exc)
            return self._fallback()
        renderer = Pipeline(mesh, sub)
        if self.mode is None and self.device.is_cpu:
            size, cfg = runs[-1]
            self.show(ds.key, size, "checking the 1-CU sub-device")
            # a CPU sub-device counts as sequential only when one thread is seen doing its work
            n = busy_threads(renderer, ds.view.camera(mesh.bounds, size), tf, cfg)
            res.meta["baseline_fission_threads"] = n
            if n != 1:
                seen = f"{n} threads ran its kernels" if n else "too little work to see how many threads ran it"
                res.meta["baseline_fission_note"] = (
                    f"device fission to 1 CU was accepted, but {seen} ({ds.label} {size}², {cfg.label}): "
                    "not shown to be a sequential run, so it was not used")
                return self._fallback()
        for size, cfg in runs:
            self.show(ds.key, size, f"{cfg.label} on 1 CU (device fission)")
            rec, _ = measuring.measure(renderer, ds.view.camera(mesh.bounds, size), tf, cfg, self.args.repeat)
            if self.device.is_cpu and rec["cpu_util"] > HONEST_CPU_UTIL:
                res.meta["baseline_fission_note"] = (
                    f"device fission to 1 CU was accepted but used {rec['cpu_util']:.2f} CPU-seconds per second"
                    f" ({ds.label} {size}², {cfg.label}): not a sequential run, so it was not used")
                return self._fallback()
            res.meta["baseline_method"] = "fission (a 1-CU sub-device)"
            res.add(self._paired(ds, mesh, tf, {"dataset": ds.key, "units": "1", "baseline_method": "fission", **rec}))
            self.progress.step()
        return "fission"

    def _fallback(self) -> str:
        known = thread_control.thread_var(self.device.device)
        method = "subprocess" if known else "unavailable"
        self.results.meta["baseline_method"] = (
            f"{thread_control.thread_method(self.device.device, 1)} in a child process" if known
            else "unavailable: no honest 1-CU run on this device")
        self.results.save()
        return method
