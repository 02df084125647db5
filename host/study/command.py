"""`vfray compare`: its command line and the Study, which runs datasets × resolutions × schedulers × cache options.

Each configuration is built and warmed up first (build and preprocessing are reported apart), then
rendered N times. Every finished configuration is appended to results.json / results.csv at once,
so an interrupted study keeps what it measured and `--resume` goes on from there."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import datetime
import json
import os
import pathlib
import sys
import time

from .. import datasets as registry
from ..cli.args import Parser
from ..errors import InputError, UsageError
from ..progress import Progress
from . import measuring, plots, tables
from .baseline import Baselines, baseline_worker, best_label
from .measuring import Config, load_dataset
from .pinned import pinned_tf
from .results import Results, _atomic_write, git_commit, host_cpu, package_versions

DEFAULT_SIZES = (512, 1024, 2048, 4096)
QUICK_SIZES = (256, 512)
QUICK_REPEAT = 3
ALL_CACHES = ("none", "hash")
PRECISIONS = ("single", "double")
IMAGE_SIZE = 1024           # the per-dataset image is rendered at the largest size <= this


class Study:
    def __init__(self, args, datasets: list[registry.Dataset], paths: dict, configs: list[Config]):
        self.args, self.datasets, self.paths, self.configs = args, datasets, paths, configs
        self.out = pathlib.Path(args.output)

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
                                 enabled=False if args.quiet else None, delay=0.0, notes=not args.quiet,
                                 unit="runs")
        self.baselines = None if args.no_baseline else Baselines(self)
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
            print(f"vfray: warning: {r['dataset']} {r['size']}^2 {r['label']} lost {r['lost_rays']} ray(s) "
                  f"{r['lost_detail']}", file=sys.stderr)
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
        from ..pipeline import Pipeline

        args, res = self.args, self.results
        todo = [(s, c) for s in args.sizes for c in self.configs if (ds.key, s, c.label, "all") not in done]
        labels = [c.label for c in self.configs]
        need_base = not args.no_baseline and any(
            (ds.key, s, best_label(res, ds.key, s, labels), "1") not in done for s in args.sizes)
        have_image = (self.out / f"image_{ds.key}.png").exists()
        if not todo and not need_base and have_image:
            self.progress.step(len(args.sizes) * (len(self.configs) + (0 if args.no_baseline else 1)))
            return
        self.show(ds.key, args.sizes[0], "loading")
        mesh, prep_s = load_dataset(ds, self.paths[ds.key])
        t0 = time.perf_counter()
        info = {"label": ds.label, "paper": ds.paper, "files": self.paths[ds.key], "scalar": mesh.scalar_name,
                "scalar_range": list(mesh.scalar_range), "points": int(mesh.counts["points"]),
                "tets": int(mesh.counts["tets"]), "boundary_faces": int(mesh.counts["boundary_faces"]),
                "faces": int(mesh.counts.get("faces", 0)), "bounds": mesh.bounds.tolist(), "view": ds.view.text,
                "view_params": dataclasses.asdict(ds.view), "preprocess_s": prep_s}
        tf = pinned_tf(mesh)
        renderers: dict = {}
        meshes = {"single": mesh}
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
                self.show(ds.key, size, cfg.label)
                r = renderers.get(cfg.label)
                if r is None:
                    if cfg.precision not in meshes:   # float64: prepared again, rounded and oriented in float64
                        meshes[cfg.precision], _ = load_dataset(ds, self.paths[ds.key], cfg.precision)
                    u0 = time.perf_counter()
                    r = renderers[cfg.label] = Pipeline(meshes[cfg.precision], self.device)
                    res.datasets[ds.key]["upload_s"] = time.perf_counter() - u0
                if finished:  # resumed: only the image is missing
                    self.write_image(ds, r.render(camera, tf, cfg.create()).image, {"label": cfg.label})
                    have_image = True
                else:
                    rec, image = measuring.measure(r, camera, tf, cfg, args.repeat, want_image)
                    if want_image:
                        self.write_image(ds, image, rec)
                        have_image = True
                    res.add({"dataset": ds.key, "units": "all", "baseline_method": None, **rec})
                self.progress.step()
        renderers.clear()
        meshes.clear()
        res.datasets[ds.key]["setup_s"] = time.perf_counter() - t0
        if self.baselines is not None:
            self.baselines.run(ds, mesh, tf, done)
        self.progress.note(f"{ds.label} done")

    def show(self, dataset: str, size, what: str) -> None:
        """The progress bar's text for the item at work."""
        self.progress.update(text=f"{dataset} {size}x{size} {what}")

    def write_image(self, ds: registry.Dataset, image, rec: dict) -> None:
        from .. import output

        attrs = {"software": "vfray compare", "vfray_scheduler": rec["label"], "vfray_device": self.device.name,
                 "vfray_dataset": ds.label, "vfray_view": ds.view.text}
        output.write_exr(self.out / f"image_{ds.key}.exr", image, attrs)
        output.write_png(self.out / f"image_{ds.key}.png", image)


def write_report(out: pathlib.Path, doc: dict) -> None:
    """tables.md and the plots from a results document {meta, datasets, records}."""
    if not doc["records"]:
        return
    _atomic_write(out / "tables.md", tables.markdown(doc))
    with contextlib.suppress(ImportError):  # matplotlib is optional for the tables
        plots.write_plots(out, doc)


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


def _params_arg(items: list[str]) -> dict:
    """--param NAME=VALUE pairs; NAME must be some scheduler's parameter (the value is checked by its type)."""
    from vfray.schedulers import all_params

    known = all_params()
    out = {}
    for item in items:
        name, eq, value = item.partition("=")
        name = name.strip().replace("-", "_")
        if not eq or not name:
            raise UsageError("--param takes NAME=VALUE", item)
        if name == "face_cache":
            raise UsageError("the cache option is --caches, not --param", item)
        if name not in known:
            raise UsageError(f"no scheduler takes a parameter '{name}'", f"valid: {', '.join(sorted(known))}")
        out[name] = value.strip()
    return out


def _sizes_arg(text: str) -> list[int]:
    try:
        sizes = sorted({int(x) for x in text.split(",") if x.strip()})
    except ValueError:
        raise UsageError("--sizes takes comma-separated integers", text) from None
    if not sizes or sizes[0] <= 0:
        raise UsageError("--sizes must be positive", text)
    return sizes


def build_parser():
    p = Parser(prog="vfray compare",
               description="Scheduler study on one device: the paper's Tables 2-5, plots and images.")
    g = p.add_argument_group("Input")
    g.add_argument("--data", metavar="DIR", help="datasets folder (default $VFRAY_DATA, else the package's own data)")
    g.add_argument("--datasets", default=None, metavar="LIST",
                   help=f"comma-separated from {','.join(registry.names())}; all (the default) = "
                        f"{','.join(registry.PAPER)}; none with --mesh")
    g.add_argument("--mesh", metavar="PATH", help="an extra mesh to study (any format vfray render reads)")
    g.add_argument("--q", metavar="Q.bin", help="PLOT3D solution for --mesh")
    g.add_argument("--mode", metavar="MODE.mod", help="SLAC mode file for --mesh")
    g.add_argument("--scalar", metavar="NAME", help="scalar of --mesh")
    g.add_argument("--view", default="default", choices=sorted(registry.VIEWS), metavar="NAME",
                   help="default: each dataset's own view; paper-z: the authors' view (orthographic down -z, up +y, "
                        "half-height = the largest half-extent) for every mesh dataset; fixed views (cube-1m) stay")
    g = p.add_argument_group("Study")
    g.add_argument("--sizes", default=None, metavar="LIST",
                   help="image sizes (default 512,1024,2048,4096; --quick 256,512)")
    g.add_argument("--schedulers", default=None, metavar="LIST", help="default all registered")
    g.add_argument("--caches", default="none,hash", metavar="LIST", help="face-buffer cache options: none,hash")
    g.add_argument("--precision", default="single", metavar="LIST",
                   help="kernel precisions: single (default), double, or single,double (what float64 costs: every "
                        "configuration in both, tabled side by side)")
    g.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="a scheduler parameter for every scheduler that takes it (repeatable; "
                        "`vfray render --scheduler help` lists them), e.g. --param sets=2")
    g.add_argument("--repeat", type=int, default=None, metavar="N",
                   help="timed renders after one warm-up (default 5; --quick 3)")
    g.add_argument("--quick", action="store_true",
                   help=f"sizes {','.join(map(str, QUICK_SIZES))}, repeat {QUICK_REPEAT}")
    g.add_argument("--no-baseline", action="store_true", help="skip the 1-compute-unit runs (Table 3)")
    g.add_argument("--resume", action="store_true", help="keep the configurations already in DIR/results.json")
    g = p.add_argument_group("Device")
    g.add_argument("--device", metavar="SPEC", help="OpenCL device: P:D index or a name substring")
    g = p.add_argument_group("Output")
    g.add_argument("-o", "--output", default="compare-out", metavar="DIR", help="output folder (default compare-out)")
    g.add_argument("--quiet", action="store_true", help="no progress or summary on stderr")
    g.add_argument("--tables-only", action="store_true",
                   help="measure nothing: rewrite tables.md and the plots from DIR/results.json")
    p.add_argument("--baseline-worker", metavar="JOB", help=argparse.SUPPRESS)
    return p


def main(argv=None) -> int:
    from vfray import schedulers as _S  # noqa: F401  (registers)
    from vfray.schedulers import configurations, distributors, names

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
    scheds = _csv_list(args.schedulers, names(), "scheduler") if args.schedulers else distributors()
    caches = _csv_list(args.caches, ALL_CACHES, "cache option")
    fixed = _params_arg(args.param or [])
    precisions = _csv_list(args.precision, PRECISIONS, "precision")
    # a configuration's precisions back to back: the machine's drift between them stays small
    configs = [Config.of(n, params, p) for s in scheds for c in caches
               for n, params in configurations([s], **fixed, face_cache=c) for p in precisions]
    if not configs:
        raise UsageError("no configuration to run", "--schedulers / --caches")
    for cfg in configs:  # creating each checks its parameters' values now, not hours into the study
        cfg.label
    default_ds = "none" if args.mesh and args.datasets is None else "all"
    keys = _csv_list(args.datasets if args.datasets is not None else default_ds, registry.names(), "dataset", "none",
                     every=registry.PAPER)
    data = pathlib.Path(args.data) if args.data else registry.data_dir()
    datasets = [registry.with_view(registry.get(k), args.view) for k in keys]
    paths = {}
    for ds in datasets:
        paths[ds.key] = registry.paths(ds, data)
    if args.mesh:
        stem = pathlib.Path(args.mesh).name.split(".")[0] or "mesh"
        ds = registry.Dataset(stem, stem, "–", str(pathlib.Path(args.mesh).resolve()), args.scalar,
                              registry.VIEWS[args.view] or registry.MESH_VIEW,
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
