"""SHA-256 digests of the frames a refactor must leave bitwise unchanged, as JSON on standard output (or -o):
the harness views (the paper's datasets, `default` and `paper-z`) at 256² for every scheduler x face-cache
option on one device, and one frame each over two queues of the device, over 2 MPI ranks in image mode and
over 2 MPI ranks in data mode (the command line, EXR pixels only).

    .venv/bin/python scripts/image_digests.py -o before.json     # on the commit before
    .venv/bin/python scripts/image_digests.py -o after.json      # on the change
    diff before.json after.json

The device is the suite's (vfray.device.suite_spec: $PYOPENCL_CTX, else the CPU runtime that builds)."""

import argparse
import hashlib
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

import numpy as np

from vfray import datasets as registry
from vfray import schedulers as S
from vfray.device import open_device, suite_spec
from vfray.output import read_exr
from vfray.pipeline import render_prepared
from vfray.study.pinned import pinned_tf


def digest(a) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:24]


def harness(spec: str, size: int) -> dict:
    dev = open_device(spec)
    out = {}
    for key in registry.PAPER:
        for view in registry.VIEWS:
            ds = registry.with_view(registry.get(key), view)
            mesh = registry.load_prepared(ds)
            tf, cam = pinned_tf(mesh), ds.view.camera(mesh.bounds, size)
            for name in S.distributors():
                for cache in ("none", "hash"):
                    res = render_prepared(mesh, cam, tf, name, dev, face_cache=cache)
                    out[f"{key}/{view}/{name}/{cache}"] = digest(res.image)
            print(f"image_digests: {key} {view} done", file=sys.stderr, flush=True)
    return out


def command_frames(spec: str, size: int) -> dict:
    """Blunt Fin through `vfray render`: two queues of one device, 2 ranks image mode, 2 ranks data mode."""
    bf = registry.data_dir() / "blunt_fin"
    mesh = [str(bf / "bluntfinxyz.bin"), "--q", str(bf / "bluntfinq.bin"), "--scalar", "density",
            "--width", str(size), "--height", str(size), "--quiet"]
    mpiexec = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or shutil.which("mpiexec")
    runs = {"devices": [sys.executable, "-m", "vfray", "render", *mesh, "--device", f"{spec},{spec}"],
            "mpi-image": [mpiexec, "-n", "2", sys.executable, "-m", "vfray", "render", *mesh, "--device", spec],
            "mpi-data": [mpiexec, "-n", "2", sys.executable, "-m", "vfray", "render", *mesh, "--device", spec,
                         "--distribute", "data"]}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, cmd in runs.items():
            path = pathlib.Path(tmp) / f"{name}.exr"
            subprocess.run([*cmd, "-o", str(path)], check=True, timeout=600)
            out[f"blunt_fin/cli/{name}"] = digest(read_exr(path))
            print(f"image_digests: {name} done", file=sys.stderr, flush=True)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", help="write the JSON here (default: standard output)")
    ap.add_argument("--size", type=int, default=256)
    a = ap.parse_args()
    spec = suite_spec()
    doc = {**harness(spec, a.size), **command_frames(spec, a.size)}
    text = json.dumps(doc, indent=1, sort_keys=True) + "\n"
    if a.output:
        pathlib.Path(a.output).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
