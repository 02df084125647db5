"""`vfray compare`: the scheduler study of the paper's §7 (Tables 2–5) on any OpenCL device.

Datasets × resolutions × schedulers × cache options; each configuration is built and
warmed up first (build and preprocessing are reported apart), then rendered N times.
Every finished configuration is appended to results.json / results.csv at once, so an
interrupted study keeps what it measured and `--resume` goes on from there."""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import datetime
import io
import json
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

from .. import datasets as registry
from ..args import Parser
from ..errors import DeviceError, InputError, UsageError
from ..output import _json_default
from ..progress import Progress
from ..tf import default_for

DEFAULT_SIZES = (512, 1024, 2048, 4096)
QUICK_SIZES = (256, 512)
QUICK_REPEAT = 3
ALL_CACHES = ("none", "hash")
IMAGE_SIZE = 1024           # the per-dataset image is rendered at the largest size <= this
HONEST_CPU_UTIL = 1.3       # a 1-CU CPU run using more CPU-seconds per second than this is not sequential
CONTENDED_CPU = 0.25        # other processes using more CPU-seconds per second than this spoil a timing
TARGET = {"dataset": "blunt_fin", "size": 512, "traverse_s": 0.05, "speedup": 1.8, "bytes_per_tet": 40.0}


# -- one configuration ---------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Config:
    scheduler: str
    cache: str

    @property
    def label(self) -> str:
        return self.scheduler if self.cache == "none" else f"{self.scheduler}+{self.cache}"

    def create(self):
        from vfray.schedulers import create

        return create(self.scheduler, face_cache=self.cache)


@contextlib.contextmanager
def capture_work(sched):
    """Collect the per-work-unit arrays the scheduler summarises (for the imbalance histogram).

    Schedulers return only min/mean/max of their work arrays; until they return the arrays,
    this wraps `summarize` in the scheduler's module for one render.  The first array is the
    cell steps per work unit (each scheduler summarises cell steps before pixels); the caller
    checks its sum against the frame's cell steps and drops it on a mismatch."""
    mod = sys.modules.get(type(sched).__module__)
    orig = getattr(mod, "summarize", None)
    seen: list = []
    if orig is None:
        yield seen
        return

    def spy(values):
        seen.append(np.array(values, copy=True))
        return orig(values)

    mod.summarize = spy
    try:
        yield seen
    finally:
        mod.summarize = orig


HIST_EDGES = np.concatenate([[0.0], np.logspace(-3, 3, 49)])  # work / mean; the first bin holds idle units


def work_histogram(values) -> dict | None:
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0 or not v.mean() > 0:
        return None
    counts, _ = np.histogram(np.clip(v / v.mean(), 0, HIST_EDGES[-1]), bins=HIST_EDGES)
    return {"edges_over_mean": HIST_EDGES.tolist(), "counts": counts.tolist(), "units": int(v.size)}


def _spread(values) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "all": list(values)}


def peak_device_bytes(renderer, sched_stats: dict, scheduler: str) -> int:
    """Mesh buffers + every pooled frame buffer the renderer holds (+ the tile set lists).

    The pool only grows, so after a configuration it holds the largest frame's buffers;
    per-frame buffers under 1 KiB (camera, TF, counters) are not counted."""
    pooled = sum(int(b.size) for b in getattr(renderer, "_pool", {}).values())
    extra = 0
    if scheduler == "tile":
        extra = 4 * (int(sched_stats.get("visible_faces", 0)) + int(sched_stats.get("sets", 0)) + 1)
    return int(renderer.device_mesh_bytes) + pooled + extra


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
    with capture_work(sched) as seen:
        warm = renderer.render(camera, tf, sched)
    work = seen[0] if seen else None
    if work is not None and int(np.asarray(work, np.int64).sum()) != warm.stats["cell_steps"]:
        work = None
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
        "width": camera.width, "height": camera.height, "size": camera.width,
        "compute_units": renderer.device.compute_units, "repeat": len(runs),
        "build_s": build_s,
        "traverse_median_s": tr["median"], "traverse_min_s": tr["min"], "traverse_max_s": tr["max"],
        "traverse_all_s": tr["all"],
        "total_median_s": tot["median"], "total_min_s": tot["min"], "total_max_s": tot["max"], "total_all_s": tot["all"],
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
        "work_histogram": work_histogram(work) if work is not None else None,
        "cache_hits": ss.get("cache_hits"), "cache_misses": ss.get("cache_misses"),
        "cache_hit_rate": ss.get("cache_hit_rate"),
        "overlap": ss.get("overlap"), "host_s": ss.get("host_s"), "host_hidden_s": ss.get("host_hidden_s"),
        "tile_sets": ss.get("sets"), "tiles": ss.get("tiles"),
        "device_mesh_bytes": int(renderer.device_mesh_bytes),
        "bytes_per_tet": renderer.device_mesh_bytes / max(n_tets, 1),
        "peak_device_bytes": peak_device_bytes(renderer, {**ss, "visible_faces": last["visible_faces"]}, cfg.scheduler),
        "lost_rays": last["lost_rays"], "lost_detail": last["lost_detail"],
        "cpu_util": cpu / wall if wall > 0 else 0.0,
        "others_cpu": others, "contended": bool(others is not None and others > CONTENDED_CPU),
    }
    return rec, (res.image if want_image else None)


# -- the study --------------------------------------------------------------------------
CSV_COLUMNS = [
    "dataset", "size", "label", "scheduler", "cache", "units", "compute_units", "baseline_method", "repeat",
    "traverse_median_s", "traverse_min_s", "traverse_max_s", "total_median_s", "total_min_s", "total_max_s",
    "device_traverse_median_s", "build_s", "rays", "segments", "cell_steps", "rays_per_s", "steps_per_s",
    "visible_faces", "max_depth_complexity", "launches", "work_unit", "imbalance", "work_min", "work_mean",
    "work_max", "work_units", "pixels_imbalance", "cache_hit_rate", "cache_hits", "cache_misses", "overlap",
    "host_s", "host_hidden_s", "tile_sets", "device_mesh_bytes", "bytes_per_tet", "peak_device_bytes",
    "lost_rays", "cpu_util", "others_cpu", "contended", "busy_threads", "paired_traverse_median_s", "code", "finished",
]
# the study's own facts, repeated on every CSV row so each row stands alone
CSV_META = ["device", "platform", "opencl_version", "driver_version", "host_cpu", "vfray", "numpy", "pyopencl", "date"]


def csv_meta(meta: dict) -> dict:
    d, pk = meta["device"], meta["packages"]
    return {"device": d["name"], "platform": d["platform"], "opencl_version": d["device_version"],
            "driver_version": d["driver_version"], "host_cpu": meta["host_cpu"], "vfray": pk.get("vfray"),
            "numpy": pk.get("numpy"), "pyopencl": pk.get("pyopencl"), "date": meta["date"]}


def record_key(rec: dict) -> tuple:
    return (rec["dataset"], int(rec["size"]), rec["label"], rec["units"])


def host_cpu() -> str:
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def package_versions() -> dict:
    import vfray

    out = {"vfray": vfray.__version__, "numpy": np.__version__, "python": platform.python_version()}
    try:
        import pyopencl

        out["pyopencl"] = pyopencl.VERSION_TEXT
    except ImportError:  # pragma: no cover
        pass
    try:
        import matplotlib

        out["matplotlib"] = matplotlib.__version__
    except ImportError:  # pragma: no cover
        pass
    return out


def git_commit() -> str | None:
    """The checkout's commit, with `+modified: files` when tracked files differ from it (None outside git)."""
    repo = pathlib.Path(__file__).resolve().parents[2]
    try:
        r = subprocess.run(["git", "-C", str(repo), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5)
        if r.returncode != 0 or not r.stdout.strip():
            return None
        d = subprocess.run(["git", "-C", str(repo), "diff", "--name-only", "HEAD"], capture_output=True, text=True, timeout=5)
        dirty = " ".join(d.stdout.split())
        return r.stdout.strip() + (f" +modified: {dirty}" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def _atomic_write(path: pathlib.Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class Results:
    """results.json + results.csv, rewritten (temp file, then rename) after every configuration."""

    def __init__(self, out: pathlib.Path, meta: dict, resume: bool):
        self.out = out
        self.path = out / "results.json"
        self.meta = meta
        self.datasets: dict = {}
        self.records: list[dict] = []
        if resume and self.path.is_file():
            old = json.loads(self.path.read_text())
            old_dev = old.get("meta", {}).get("device", {}).get("name")
            if old_dev and old_dev != meta["device"]["name"]:
                raise UsageError(f"--resume: {self.path} was measured on '{old_dev}', not '{meta['device']['name']}'",
                                 "use another -o DIR")
            self.records = old.get("records", [])
            self.datasets = old.get("datasets", {})
            for k in ("baseline_method", "baseline_fission_note", "baseline_fission_threads"):
                if old.get("meta", {}).get(k) is not None:
                    self.meta[k] = old["meta"][k]
            self.meta["resumed_from"] = old.get("meta", {}).get("date")

    def done(self) -> set:
        """Keys of the finished configurations.  One timed on a busy machine, or by another commit of
        the code, counts as not done, so --resume re-measures it."""
        code = self.meta.get("code")
        return {record_key(r) for r in self.records
                if not r.get("contended") and (code is None or r.get("code") in (None, code))}

    def add(self, rec: dict) -> None:
        rec["finished"] = datetime.datetime.now().isoformat(timespec="seconds")
        rec["code"] = self.meta.get("code")
        if rec["units"] == "1":  # one baseline per dataset x size: a re-measured one may be of another best config
            same = lambda r: (r["dataset"], int(r["size"]), r["units"]) == (rec["dataset"], int(rec["size"]), "1")  # noqa: E731
        else:
            same = lambda r: record_key(r) == record_key(rec)  # noqa: E731
        self.records = [r for r in self.records if not same(r)] + [rec]
        self.save()

    def find(self, dataset, size, label, units="all") -> dict | None:
        for r in self.records:
            if record_key(r) == (dataset, int(size), label, units):
                return r
        return None

    def doc(self) -> dict:
        return {"meta": self.meta, "datasets": self.datasets, "records": self.records}

    def save(self) -> None:
        self.meta["load_average_end"] = list(os.getloadavg())
        doc = self.doc()
        _atomic_write(self.path, json.dumps(doc, indent=1, default=_json_default) + "\n")
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS + CSV_META, extrasaction="ignore")
        w.writeheader()
        extra = csv_meta(self.meta)
        for r in self.records:
            w.writerow({**{k: ("" if r.get(k) is None else r.get(k)) for k in CSV_COLUMNS}, **extra})
        _atomic_write(self.out / "results.csv", buf.getvalue())


def _doing(dataset: str, size, what: str) -> str:
    """The progress bar's text for the item at work."""
    return f"{dataset} {size}x{size} {what}"


def load_dataset(ds: registry.Dataset, paths: dict):
    """(TetMesh, seconds): the load (from PATHS, or generated) and preprocessing, timed apart from rendering."""
    t0 = time.perf_counter()
    mesh = registry.load(dataclasses.replace(ds, **paths))
    return mesh, time.perf_counter() - t0


def _thread_ticks() -> dict | None:
    """CPU clock ticks (user + system) of each thread of this process but the main one; None off Linux."""
    out = {}
    try:
        for task in pathlib.Path("/proc/self/task").iterdir():
            if int(task.name) == os.getpid():
                continue
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
            out[task.name] = int(fields[11]) + int(fields[12])
    except (OSError, ValueError, IndexError):
        return None
    return out


def busy_threads(renderer, camera, tf, cfg: Config, min_ticks: int = 20, max_s: float = 2.0) -> int | None:
    """How many device threads really work while RENDERER renders (repeats until one has MIN_TICKS of CPU).

    A sub-device of one compute unit is sequential only if one thread does the kernels' work;
    PoCL's pthread driver accepts the partition and still runs its whole thread pool.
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
    """Run the 1-CU measurements in a child process with PoCL limited to one thread."""
    jobfile = out / f".baseline-{job['dataset']['key']}.json"
    recfile = out / f".baseline-{job['dataset']['key']}.jsonl"
    jobfile.write_text(json.dumps(job))
    recfile.unlink(missing_ok=True)
    env = dict(os.environ, POCL_MAX_PTHREAD_COUNT="1")
    try:
        r = subprocess.run([sys.executable, "-m", "vfray", "compare", "--baseline-worker", str(jobfile), "-o", str(recfile)],
                           env=env, capture_output=True, text=True)
    finally:
        recs = [json.loads(x) for x in recfile.read_text().splitlines() if x.strip()] if recfile.exists() else []
        jobfile.unlink(missing_ok=True)
        recfile.unlink(missing_ok=True)
    if r.returncode != 0 and not recs:
        tail = (r.stderr or "").strip().splitlines()[-1:] or ["no message"]
        raise DeviceError(f"the one-thread baseline process failed: {tail[0]}", "POCL_MAX_PTHREAD_COUNT=1")
    return recs


def baseline_worker(jobfile: str, recfile: str) -> int:
    """Child side of baseline_in_subprocess: one dataset, the listed (size, config) pairs, one JSON line each."""
    from ..device import open_device
    from ..render import Renderer

    job = json.loads(pathlib.Path(jobfile).read_text())
    dj = job["dataset"]
    ds = registry.Dataset(**dict(dj, view=registry.view_from_dict(dj["view"])))
    mesh, _ = load_dataset(ds, {"mesh": ds.mesh, "q": ds.q, "mode": ds.mode})
    dev = open_device(job["device"])
    renderer = Renderer(mesh, dev)
    tf = default_for(mesh)
    size, sched, cache = job["runs"][-1]
    threads = busy_threads(renderer, ds.view.camera(mesh.bounds, size), tf, Config(sched, cache))
    with open(recfile, "a") as f:
        for size, sched, cache in job["runs"]:
            rec, _ = measure(renderer, ds.view.camera(mesh.bounds, size), tf, Config(sched, cache), job["repeat"])
            rec["busy_threads"] = threads
            f.write(json.dumps(rec, default=_json_default) + "\n")
            f.flush()
    return 0


class Study:
    def __init__(self, args, datasets: list[registry.Dataset], paths: dict, configs: list[Config]):
        self.args, self.datasets, self.paths, self.configs = args, datasets, paths, configs
        self.out = pathlib.Path(args.output)
        self.baseline_mode = None   # None (untried), "fission", "subprocess" or "unavailable"

    def run(self) -> int:
        from ..device import open_device

        args = self.args
        self.device = open_device(args.device)
        meta = {
            "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            "argv": sys.argv[1:] if args.argv is None else args.argv,
            "device": self.device.info(), "host_cpu": host_cpu(), "host_cpus": os.cpu_count(),
            "packages": package_versions(), "git_commit": git_commit(),
            "code": (git_commit() or "").split(" ")[0] or None,
            "sizes": args.sizes, "schedulers": [c.label for c in self.configs], "repeat": args.repeat,
            "quick": args.quick, "baseline": not args.no_baseline, "baseline_method": None,
            "load_average_start": list(os.getloadavg()),
        }
        self.results = Results(self.out, meta, args.resume)
        done = self.results.done()
        n_base = 0 if args.no_baseline else len(self.datasets) * len(args.sizes)
        self.progress = Progress("compare", len(self.datasets) * len(args.sizes) * len(self.configs) + n_base,
                                 enabled=sys.stderr.isatty() and not args.quiet, delay=0.0, notes=not args.quiet)
        t0 = time.perf_counter()
        interrupted = False
        try:
            for ds in self.datasets:
                self.run_dataset(ds, done)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            self.progress.close()
        self.results.meta["study_s"] = time.perf_counter() - t0
        self.results.save()
        write_report(self.out, self.results.doc())
        busy = [r for r in self.results.records if r.get("contended")]
        if busy:
            print(f"vfray: warning: {len(busy)} configuration(s) were timed while other processes used the CPU "
                  "(marked † in tables.md); --resume re-measures them", file=sys.stderr)
        lost = [r for r in self.results.records if r["lost_rays"]]
        for r in lost:
            print(f"vfray: warning: {r['dataset']} {r['size']}^2 {r['label']} lost {r['lost_rays']} ray(s) {r['lost_detail']}",
                  file=sys.stderr)
        n = len(self.results.records)
        if interrupted:
            print(f"vfray: compare interrupted; kept {n} finished configuration(s) in {self.out} (--resume goes on)",
                  file=sys.stderr)
            return 130
        if not args.quiet:
            print(f"vfray: compare: {n} configuration(s) in {time.perf_counter() - t0:.0f} s -> {self.out}/tables.md",
                  file=sys.stderr)
        return 0

    def run_dataset(self, ds: registry.Dataset, done: set) -> None:
        from ..render import Renderer

        args, res = self.args, self.results
        todo = [(s, c) for s in args.sizes for c in self.configs if (ds.key, s, c.label, "all") not in done]
        labels = [c.label for c in self.configs]
        need_base = not args.no_baseline and any(
            (ds.key, s, best_label(res, ds.key, s, labels), "1") not in done for s in args.sizes)
        have_image = (self.out / f"image_{ds.key}.png").exists()
        if not todo and not need_base and have_image:
            self.progress.step(len(args.sizes) * (len(self.configs) + (0 if args.no_baseline else 1)))
            return
        self.progress.update(text=_doing(ds.key, args.sizes[0], "loading"))
        mesh, prep_s = load_dataset(ds, self.paths[ds.key])
        t0 = time.perf_counter()
        info = {"label": ds.label, "paper": ds.paper, "files": self.paths[ds.key], "scalar": mesh.scalar_name,
                "scalar_range": list(mesh.scalar_range), "points": int(mesh.counts["points"]),
                "tets": int(mesh.counts["tets"]), "boundary_faces": int(mesh.counts["boundary_faces"]),
                "faces": int(mesh.counts.get("faces", 0)), "bounds": mesh.bounds.tolist(), "view": ds.view.text,
                "view_params": dataclasses.asdict(ds.view), "preprocess_s": prep_s}
        tf = default_for(mesh)
        renderers: dict = {}
        image_size = max([s for s in args.sizes if s <= IMAGE_SIZE] or [min(args.sizes)])
        info["image_size"] = image_size
        info["camera"] = {str(s): ds.view.camera(mesh.bounds, s).describe() for s in args.sizes}
        res.datasets[ds.key] = {**res.datasets.get(ds.key, {}), **info}
        for size in args.sizes:
            camera = ds.view.camera(mesh.bounds, size)
            for cfg in self.configs:
                want_image = size == image_size and not have_image
                finished = (ds.key, size, cfg.label, "all") in done
                if finished and not want_image:
                    self.progress.step()
                    continue
                self.progress.update(text=_doing(ds.key, size, cfg.label))
                r = renderers.get(cfg.label)
                if r is None:
                    u0 = time.perf_counter()
                    r = renderers[cfg.label] = Renderer(mesh, self.device)
                    res.datasets[ds.key]["upload_s"] = time.perf_counter() - u0
                if finished:  # resumed: only the image is missing
                    self.write_image(ds, r.render(camera, tf, cfg.create()).image, {"label": cfg.label})
                    have_image = True
                else:
                    rec, image = measure(r, camera, tf, cfg, args.repeat, want_image)
                    if want_image:
                        self.write_image(ds, image, rec)
                        have_image = True
                    res.add({"dataset": ds.key, "units": "all", "baseline_method": None, **rec})
                self.progress.step()
        renderers.clear()
        res.datasets[ds.key]["setup_s"] = time.perf_counter() - t0
        if not args.no_baseline:
            self.run_baseline(ds, mesh, tf, done)
        self.progress.note(f"{ds.label} done")

    def write_image(self, ds: registry.Dataset, image, rec: dict) -> None:
        from .. import output

        attrs = {"software": "vfray compare", "vfray_scheduler": rec["label"], "vfray_device": self.device.name,
                 "vfray_dataset": ds.label, "vfray_view": ds.view.text}
        output.write_exr(self.out / f"image_{ds.key}.exr", image, attrs)
        output.write_png(self.out / f"image_{ds.key}.png", image)

    # -- Table 3: the same kernels on one compute unit ----------------------------------------
    def run_baseline(self, ds: registry.Dataset, mesh, tf, done: set) -> None:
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
        method = self.baseline_mode
        if method in (None, "fission"):
            method = self.baseline_mode = self._baseline_fission(ds, mesh, tf, runs)
        if method == "subprocess":
            self.progress.update(text=_doing(ds.key, runs[0][0], "1 CU (POCL_MAX_PTHREAD_COUNT=1, child process)"))
            job = {"dataset": {**dataclasses.asdict(ds), **self.paths[ds.key]}, "device": self.args.device,
                   "repeat": self.args.repeat, "runs": [(s, c.scheduler, c.cache) for s, c in runs]}
            job["dataset"]["view"] = dataclasses.asdict(ds.view)
            for rec in baseline_in_subprocess(job, self.out):
                rec = {"dataset": ds.key, "units": "1", "baseline_method": "POCL_MAX_PTHREAD_COUNT=1", **rec}
                res.add(self._paired(ds, mesh, tf, rec))
                self.progress.step()
        elif method == "unavailable":
            self.progress.step(len(runs))

    def _paired(self, ds, mesh, tf, base: dict) -> dict:
        """BASE (a 1-CU record) plus the same configuration re-timed on the whole device right after it.

        Timings on a shared machine drift by tens of percent over minutes; the speedup is taken
        between two runs seconds apart, not between runs of different passes."""
        from ..render import Renderer

        if getattr(self, "_pair_renderer", (None, None))[0] != ds.key:
            self._pair_renderer = (ds.key, Renderer(mesh, self.device))
        cfg = Config(base["scheduler"], base["cache"])
        self.progress.update(text=_doing(ds.key, base["size"], f"{cfg.label} again on all CUs (paired with 1 CU)"))
        rec, _ = measure(self._pair_renderer[1], ds.view.camera(mesh.bounds, base["size"]), tf, cfg, self.args.repeat)
        base["paired_traverse_median_s"] = rec["traverse_median_s"]
        base["paired_traverse_all_s"] = rec["traverse_all_s"]
        base["paired_compute_units"] = rec["compute_units"]
        base["paired_others_cpu"] = rec["others_cpu"]
        base["contended"] = bool(base.get("contended") or rec["contended"])
        return base

    def _baseline_fission(self, ds, mesh, tf, runs) -> str:
        """Try a 1-CU sub-device; keep it only if it really runs on one CPU thread (CPU time / wall time)."""
        from ..device import open_device
        from ..render import Renderer

        res = self.results
        try:
            sub = open_device(self.args.device, sub_units=1)
        except DeviceError as exc:
            res.meta["baseline_fission_note"] = str(exc)
            return self._fallback()
        renderer = Renderer(mesh, sub)
        if self.baseline_mode is None and self.device.is_cpu:
            size, cfg = runs[-1]
            self.progress.update(text=_doing(ds.key, size, "checking the 1-CU sub-device"))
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
            self.progress.update(text=_doing(ds.key, size, f"{cfg.label} on 1 CU (device fission)"))
            rec, _ = measure(renderer, ds.view.camera(mesh.bounds, size), tf, cfg, self.args.repeat)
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
        method = "subprocess" if self.device.is_pocl else "unavailable"
        self.results.meta["baseline_method"] = ("POCL_MAX_PTHREAD_COUNT=1 (PoCL in a child process)" if method == "subprocess"
                                                else "unavailable: no honest 1-CU run on this device")
        self.results.save()
        return method


# -- tables and plots --------------------------------------------------------------------------
def _fmt_s(v) -> str:
    if v is None:
        return "–"
    return f"{v:.3f}" if v < 10 else f"{v:.1f}"


def _cell(results, ds, size, label, key="traverse_median_s") -> str:
    r = _find(results, ds, size, label)
    if r is None:
        return "–"
    mark = (" ‡" if r["lost_rays"] else "") + (" †" if r.get("contended") else "")
    return _fmt_s(r[key]) + mark


def _find(results, ds, size, label, units="all"):
    for r in results:
        if (r["dataset"], int(r["size"]), r["label"], r["units"]) == (ds, int(size), label, units):
            return r
    return None


def _sizes(results) -> list[int]:
    return sorted({int(r["size"]) for r in results})


def _datasets(doc) -> list[str]:
    """Datasets with records, in the study's order (re-measured records do not reorder them)."""
    have = {r["dataset"] for r in doc["records"]}
    order = [k for k in doc.get("datasets", {}) if k in have]
    return order + sorted(have - set(order))


def _ds_label(doc, key) -> str:
    return doc["datasets"].get(key, {}).get("label", key)


def pair_table(doc, title: str, pair: list[tuple[str, str]], note: str = "") -> str:
    """Rows: resolution; columns: datasets grouped by scheduler (the paper's layout)."""
    recs, dss = doc["records"], _datasets(doc)
    head = "| Resolution | " + " | ".join(f"{name}<br>{_ds_label(doc, d)}" for _, name in pair for d in dss) + " |"
    lines = [f"### {title}", "", head, "|---" * (1 + len(pair) * len(dss)) + "|"]
    for s in _sizes(recs):
        lines.append(f"| {s} × {s} | " + " | ".join(_cell(recs, d, s, lab) for lab, _ in pair for d in dss) + " |")
    if note:
        lines += ["", note]
    return "\n".join(lines) + "\n"


def speedups(doc) -> list[dict]:
    """Per dataset × size: the best configuration, its 1-CU time and the measured speedup."""
    out = []
    for d in _datasets(doc):
        for s in _sizes(doc["records"]):
            base = [r for r in doc["records"] if r["dataset"] == d and int(r["size"]) == s and r["units"] == "1"]
            if not base:
                continue
            b = base[0]
            best = _find(doc["records"], d, s, b["label"])
            if best is None:
                continue
            all_s = b.get("paired_traverse_median_s") or best["traverse_median_s"]
            out.append({"dataset": d, "size": s, "label": b["label"], "baseline_s": b["traverse_median_s"],
                        "best_s": all_s, "speedup": b["traverse_median_s"] / all_s,
                        "method": b["baseline_method"], "baseline_cpu_util": b["cpu_util"],
                        "best_cpu_util": best["cpu_util"], "units": best["compute_units"],
                        "contended": bool(b.get("contended") or best.get("contended"))})
    return out


def speedup_table(doc) -> str:
    sp, dss = speedups(doc), _datasets(doc)
    if not sp:
        return "### Speedups over the sequential baseline (Table 3)\n\nNo baseline was measured (`--no-baseline`).\n"
    get = {(x["dataset"], x["size"]): x for x in sp}
    head = ("| Resolution | " + " | ".join(f"1 CU<br>{_ds_label(doc, d)}" for d in dss) + " | "
            + " | ".join(f"speedup<br>{_ds_label(doc, d)}" for d in dss) + " |")
    lines = ["### Speedups over the sequential baseline (Table 3)", "",
             "Traversal medians (s) of the best configuration on one compute unit, and its speedup "
             "(1-CU median / the median of the same configuration re-timed on all compute units right after "
             "it); the configuration is named under the table.", "",
             head, "|---" * (1 + 2 * len(dss)) + "|"]
    for s in _sizes(doc["records"]):
        row = [_fmt_s(get[(d, s)]["baseline_s"]) if (d, s) in get else "–" for d in dss]
        row += [f"{get[(d, s)]['speedup']:.2f}×" + (" †" if get[(d, s)]["contended"] else "") if (d, s) in get else "–"
                for d in dss]
        lines.append(f"| {s} × {s} | " + " | ".join(row) + " |")
    lines += ["", "Best configuration per cell: " + "; ".join(
        f"{_ds_label(doc, x['dataset'])} {x['size']}²: {x['label']}" for x in sp) + "."]
    methods = sorted({r["baseline_method"] for r in doc["records"] if r["units"] == "1" and r.get("baseline_method")})
    method = doc["meta"].get("baseline_method") or ", ".join(methods) or "none"
    lines += ["", f"Baseline method: {method}."]
    if doc["meta"].get("baseline_fission_note"):
        lines += [f"Device fission: {doc['meta']['baseline_fission_note']}."]
    return "\n".join(lines) + "\n"


def all_table(doc) -> str:
    """Every configuration with every figure, one row each."""
    lines = ["### Every configuration", "",
             "| dataset | size | configuration | CUs | traverse median [min, max] s | total median s | Mrays/s | "
             "Msteps/s | work unit | work min / mean / max | imbalance | hit rate | overlap | mesh B/tet | "
             "peak device MiB | others' CPU | lost |",
             "|---" * 17 + "|"]
    rank = {d: i for i, d in enumerate(_datasets(doc))}
    for r in sorted(doc["records"], key=lambda r: (rank[r["dataset"]], r["units"] != "all", int(r["size"]), r["label"])):
        hr = "–" if r.get("cache_hit_rate") is None else f"{100 * r['cache_hit_rate']:.1f} %"
        ov = "–" if r.get("overlap") is None else f"{100 * r['overlap']:.0f} %"
        unit = r["work_unit"].split(" (")[0]
        oc = "–" if r.get("others_cpu") is None else f"{r['others_cpu']:.2f}" + (" †" if r.get("contended") else "")
        lines.append(
            f"| {_ds_label(doc, r['dataset'])} | {r['size']} | {r['label']} | {r['compute_units']} | "
            f"{r['traverse_median_s']:.3f} [{r['traverse_min_s']:.3f}, {r['traverse_max_s']:.3f}] | "
            f"{r['total_median_s']:.3f} | {r['rays_per_s'] / 1e6:.2f} | {r['steps_per_s'] / 1e6:.1f} | {unit} | "
            f"{r['work_min']} / {r['work_mean']:.0f} / {r['work_max']} | {r['imbalance']:.2f} | {hr} | {ov} | "
            f"{r['bytes_per_tet']:.1f} | {r['peak_device_bytes'] / 2**20:.1f} | {oc} | "
            f"{'**' + str(r['lost_rays']) + '**' if r['lost_rays'] else 0} |")
    return "\n".join(lines) + "\n"


def target_check(doc) -> tuple[str, list[dict]]:
    t = TARGET
    recs = [r for r in doc["records"] if r["dataset"] == t["dataset"] and int(r["size"]) == t["size"]
            and r["units"] == "all" and not r["lost_rays"]]
    lines = [f"### Target check: Blunt Fin {t['size']}², best scheduler, traversal median", ""]
    if not recs:
        return "\n".join(lines + ["Not measured (the study did not include Blunt Fin at 512²).", ""]), []
    best = min(recs, key=lambda r: r["traverse_median_s"])
    sp = {(x["dataset"], x["size"]): x for x in speedups(doc)}.get((t["dataset"], t["size"]))
    rows = [{"what": f"traversal median ({best['label']})", "value": best["traverse_median_s"], "target": t["traverse_s"],
             "ok": best["traverse_median_s"] <= t["traverse_s"], "text": f"{best['traverse_median_s']:.3f} s",
             "goal": f"≤ {t['traverse_s']} s"}]
    if sp:
        rows.append({"what": f"speedup over its own 1-CU run ({sp['label']}, {sp['method']})", "value": sp["speedup"],
                     "target": t["speedup"], "ok": sp["speedup"] >= t["speedup"], "text": f"{sp['speedup']:.2f}×",
                     "goal": f"≥ {t['speedup']}×"})
    else:
        rows.append({"what": "speedup over its own 1-CU run", "value": None, "target": t["speedup"], "ok": None,
                     "text": "not measured", "goal": f"≥ {t['speedup']}×"})
    rows.append({"what": "device mesh bytes per tet", "value": best["bytes_per_tet"], "target": t["bytes_per_tet"],
                 "ok": best["bytes_per_tet"] <= t["bytes_per_tet"], "text": f"{best['bytes_per_tet']:.1f} B",
                 "goal": f"≤ {t['bytes_per_tet']:.0f} B"})
    lines += ["| figure | measured | target | status |", "|---|---|---|---|"]
    for x in rows:
        status = "not measured" if x["ok"] is None else ("met" if x["ok"] else f"missed ({_miss(x)})")
        lines.append(f"| {x['what']} | {x['text']} | {x['goal']} | {status} |")
    return "\n".join(lines) + "\n", rows


def _miss(x) -> str:
    v, t = x["value"], x["target"]
    return f"{v / t:.2f}× over" if v > t else f"{t / v:.2f}× short"


def write_report(out: pathlib.Path, doc: dict) -> None:
    """tables.md and the plots from a results document {meta, datasets, records}."""
    if not doc["records"]:
        return
    m = doc["meta"]
    dev = m["device"]
    head = [f"# vfray scheduler study", "",
            f"Device: {dev['name']} ({dev['platform']}, {dev['device_version']}, driver {dev['driver_version']}), "
            f"{dev['compute_units']} compute units; host CPU: {m['host_cpu']} ({m['host_cpus']} CPUs); "
            f"{', '.join(f'{k} {v}' for k, v in m['packages'].items())}; {m['date']}; "
            f"repeat {m['repeat']} (median of the timed runs after one warm-up); "
            f"load average {m['load_average_start'][0]:.2f} at the start, {m['load_average_end'][0]:.2f} at the end.", "",
            "Times are the traversal stage (the scheduler's work: VF-Ray's ray casting) in seconds; kernel builds "
            "and mesh preprocessing are excluded and listed in results.json. ‡ = rays were lost (must never happen); "
            f"† = other processes used more than {CONTENDED_CPU} CPU while it was timed (`--resume` re-measures it).", ""]
    tc, _ = target_check(doc)
    parts = [
        "\n".join(head),
        pair_table(doc, "VFRay-GPU vs VFRay-CPU-GPU: face vs pixlist, no cache (Table 2)",
                   [("face", "face"), ("pixlist", "pixlist")]),
        speedup_table(doc),
        pair_table(doc, "VFRay-Cell vs VFRay-Cell-Pixel: pixlist without and with the face-buffer cache (Table 4)",
                   [("pixlist", "pixlist"), ("pixlist+hash", "pixlist+hash")]),
        pair_table(doc, "VFRay-Cell-Face vs VFRay-Cell-Tile, with the cache (Table 5)",
                   [("face+hash", "face+hash"), ("tile+hash", "tile+hash")]),
        tc,
        all_table(doc),
    ]
    _atomic_write(out / "tables.md", "\n".join(parts))
    with contextlib.suppress(ImportError):
        write_plots(out, doc)


def _size_axis(ax, sizes) -> None:
    ax.set_xscale("log", base=2)
    ax.set_xticks(sizes, [str(s) for s in sizes])
    ax.minorticks_off()


def write_plots(out: pathlib.Path, doc: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = [r for r in doc["records"] if r["units"] == "all"]
    labels = []
    for r in recs:
        if r["label"] not in labels:
            labels.append(r["label"])
    for d in _datasets(doc):
        fig, ax = plt.subplots(figsize=(5, 3.6), dpi=90)
        for lab in labels:
            rs = sorted((r for r in recs if r["dataset"] == d and r["label"] == lab), key=lambda r: r["size"])
            if not rs:
                continue
            x = [r["size"] for r in rs]
            y = np.array([r["traverse_median_s"] for r in rs])
            err = [y - [r["traverse_min_s"] for r in rs], [r["traverse_max_s"] for r in rs] - y]
            ax.errorbar(x, y, yerr=err, marker="o", ms=4, capsize=3, label=lab,
                        ls="--" if lab.endswith("+hash") else "-")
        _size_axis(ax, sorted({r["size"] for r in recs if r["dataset"] == d}))
        ax.set_yscale("log")
        ax.set_xlabel("image size (pixels per side)")
        ax.set_ylabel("traversal median (s)")
        ax.set_title(f"{_ds_label(doc, d)}: time vs resolution", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        fig.savefig(out / f"time_{d}.png")
        plt.close(fig)

    sp = speedups(doc)
    if sp:
        fig, ax = plt.subplots(figsize=(5, 3.6), dpi=90)
        for d in _datasets(doc):
            xs = sorted((x for x in sp if x["dataset"] == d), key=lambda x: x["size"])
            if xs:
                ax.plot([x["size"] for x in xs], [x["speedup"] for x in xs], marker="o", label=_ds_label(doc, d))
        cu = max(x["units"] for x in sp)
        ax.axhline(cu, color="grey", ls=":", label=f"{cu} CUs (ideal)")
        _size_axis(ax, sorted({x["size"] for x in sp}))
        ax.set_ylim(bottom=0)
        ax.set_xlabel("image size (pixels per side)")
        ax.set_ylabel("speedup over 1 CU")
        ax.set_title("best configuration vs its own 1-CU run", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "speedup.png")
        plt.close(fig)

    # Load imbalance: work per work unit / its mean for face, pixlist, tile (no cache), at one size per dataset.
    dss = _datasets(doc)
    fig, axes = plt.subplots(1, len(dss), figsize=(3.4 * len(dss), 3.2), dpi=90, squeeze=False)
    for ax, d in zip(axes[0], dss):
        sizes = sorted({r["size"] for r in recs if r["dataset"] == d})
        size = min(sizes, key=lambda s: abs(s - TARGET["size"]))
        for lab in ("face", "pixlist", "tile"):
            r = _find(recs, d, size, lab)
            h = r and r.get("work_histogram")
            if not h:
                continue
            edges, counts = np.array(h["edges_over_mean"]), np.array(h["counts"], float)
            frac = counts / max(counts.sum(), 1)
            lo = np.r_[1e-3 / 1.5, edges[1:-1]]  # idle units drawn just left of the first edge
            ax.stairs(frac, np.r_[lo, edges[-1]], label=f"{lab}: {r['work_unit'].split(' (')[0]}s, max/mean "
                      f"{r['imbalance']:.1f}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("cell steps per work unit / mean")
        ax.set_title(f"{_ds_label(doc, d)} {size}²", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6)
    axes[0][0].set_ylabel("fraction of work units")
    fig.tight_layout()
    fig.savefig(out / "imbalance.png")
    plt.close(fig)


# -- command line -----------------------------------------------------------------------------
def _csv_list(text: str, valid, what: str, empty_word: str | None = None, every=None) -> list[str]:
    """Comma-separated names from VALID; `all` for EVERY (default VALID), EMPTY_WORD (if given) for none."""
    items = [x.strip() for x in text.split(",") if x.strip()]
    if items == ["all"]:
        return list(valid if every is None else every)
    if not items or (empty_word and items == [empty_word]):
        return []
    bad = [x for x in items if x not in valid]
    if bad:
        raise UsageError(f"unknown {what} {', '.join(bad)}", f"valid: {', '.join(valid)}")
    return list(dict.fromkeys(items))


def _sizes_arg(text: str) -> list[int]:
    try:
        sizes = sorted({int(x) for x in text.split(",") if x.strip()})
    except ValueError:
        raise UsageError("--sizes takes comma-separated integers", text) from None
    if not sizes or sizes[0] <= 0:
        raise UsageError("--sizes must be positive", text)
    return sizes


def build_parser():
    p = Parser(prog="vfray compare", description="Scheduler study on one device: the paper's Tables 2-5, plots and images.")
    g = p.add_argument_group("Input")
    g.add_argument("--data", metavar="DIR", help="datasets folder (default $VFRAY_DATA or ../shared/data)")
    g.add_argument("--datasets", default=None, metavar="LIST",
                   help=f"comma-separated from {','.join(registry.names())}; all (the default) = "
                        f"{','.join(registry.PAPER)}; none with --mesh")
    g.add_argument("--mesh", metavar="PATH", help="an extra mesh to study (any format vfray render reads)")
    g.add_argument("--q", metavar="Q.bin", help="PLOT3D solution for --mesh")
    g.add_argument("--mode", metavar="MODE.mod", help="SLAC mode file for --mesh")
    g.add_argument("--scalar", metavar="NAME", help="scalar of --mesh")
    g = p.add_argument_group("Study")
    g.add_argument("--sizes", default=None, metavar="LIST", help="image sizes (default 512,1024,2048,4096; --quick 256,512)")
    g.add_argument("--schedulers", default=None, metavar="LIST", help="default all registered")
    g.add_argument("--caches", default="none,hash", metavar="LIST", help="face-buffer cache options: none,hash")
    g.add_argument("--repeat", type=int, default=None, metavar="N", help="timed renders after one warm-up (default 5; --quick 3)")
    g.add_argument("--quick", action="store_true", help=f"sizes {','.join(map(str, QUICK_SIZES))}, repeat {QUICK_REPEAT}")
    g.add_argument("--no-baseline", action="store_true", help="skip the 1-compute-unit runs (Table 3)")
    g.add_argument("--resume", action="store_true", help="keep the configurations already in DIR/results.json")
    g = p.add_argument_group("Device")
    g.add_argument("--device", metavar="SPEC", help="OpenCL device: P:D index or a name substring")
    g = p.add_argument_group("Output")
    g.add_argument("-o", "--output", default="compare-out", metavar="DIR", help="output folder (default compare-out)")
    g.add_argument("--quiet", action="store_true", help="no progress or summary on stderr")
    g.add_argument("--tables-only", action="store_true", help="measure nothing: rewrite tables.md and the plots from DIR/results.json")
    p.add_argument("--baseline-worker", metavar="JOB", help=argparse.SUPPRESS)
    return p


def main(argv=None) -> int:
    from vfray import schedulers as _S  # noqa: F401  (registers)
    from vfray.schedulers import names

    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    if args.baseline_worker:
        return baseline_worker(args.baseline_worker, args.output)
    if args.tables_only:
        path = pathlib.Path(args.output) / "results.json"
        if not path.is_file():
            raise InputError("no results.json to make tables from", str(path))
        doc = json.loads(path.read_text())
        write_report(path.parent, doc)
        return 0
    args.sizes = _sizes_arg(args.sizes) if args.sizes else list(QUICK_SIZES if args.quick else DEFAULT_SIZES)
    args.repeat = args.repeat if args.repeat is not None else (QUICK_REPEAT if args.quick else 5)
    if args.repeat < 1:
        raise UsageError("--repeat must be >= 1", str(args.repeat))
    scheds = _csv_list(args.schedulers, names(), "scheduler") if args.schedulers else names()
    caches = _csv_list(args.caches, ALL_CACHES, "cache option")
    configs = [Config(s, c) for s in scheds for c in caches]
    if not configs:
        raise UsageError("no configuration to run", "--schedulers / --caches")
    default_ds = "none" if args.mesh and args.datasets is None else "all"
    keys = _csv_list(args.datasets if args.datasets is not None else default_ds, registry.names(), "dataset", "none",
                     every=registry.PAPER)
    data = pathlib.Path(args.data) if args.data else registry.data_dir()
    datasets = [registry.get(k) for k in keys]
    paths = {}
    for ds in datasets:
        paths[ds.key] = registry.paths(ds, data)
    if args.mesh:
        stem = pathlib.Path(args.mesh).name.split(".")[0] or "mesh"
        ds = registry.Dataset(stem, stem, "–", str(pathlib.Path(args.mesh).resolve()), args.scalar, registry.MESH_VIEW,
                     q=str(pathlib.Path(args.q).resolve()) if args.q else None,
                     mode=str(pathlib.Path(args.mode).resolve()) if args.mode else None)
        if ds.key in registry.DATASETS:
            ds = dataclasses.replace(ds, key=f"mesh-{ds.key}")
        paths[ds.key] = registry.paths(ds, data)
        datasets.append(ds)
    if not datasets:
        raise UsageError("no dataset to study", "--datasets / --mesh")
    out = pathlib.Path(args.output)
    if out.exists() and not out.is_dir():
        raise UsageError("-o must name a folder", str(out))
    out.mkdir(parents=True, exist_ok=True)
    return Study(args, datasets, paths, configs).run()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
