"""The results store: results.json and results.csv, rewritten after every configuration, and the facts they record."""

from __future__ import annotations

import csv
import datetime
import io
import json
import os
import pathlib
import platform
import subprocess

import numpy as np

from ..errors import UsageError
from ..output import _json_default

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
        r = subprocess.run(["git", "-C", str(repo), "rev-parse", "--short", "HEAD"],
                           capture_output=True, text=True, timeout=5)
        if r.returncode != 0 or not r.stdout.strip():
            return None
        d = subprocess.run(["git", "-C", str(repo), "diff", "--name-only", "HEAD"],
                           capture_output=True, text=True, timeout=5)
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
