"""`mpiexec -n N vfray render`: image-parallel over MPI ranks (vfray.mpi), bitwise one process's image; and
every kind of failure ends the job non-zero, with one line from rank 0 and no output."""

import json
import os
import re
import shutil
import subprocess
import sys

import meshio
import numpy as np
import pytest

import meshgen
import vfray
from vfray.output import read_exr

MPIEXEC = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or shutil.which("mpiexec")


def test_mpi_is_installed_by_the_test_extra():
    import mpi4py  # noqa: F401

    assert MPIEXEC, "mpiexec not found: the test extra installs mpich"


def _mpirun(n, args, *, env=None, timeout=120):
    cmd = [MPIEXEC, "-n", str(n), sys.executable, "-m", "vfray", "render", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env={**os.environ, **(env or {})})


@pytest.fixture(scope="module")
def tunnels(tmp_path_factory):
    """A block with a hole through it (non-convex: rays leave and re-enter), scalar varying."""
    pts, tets = meshgen.block_with_hole(6, 3)
    path = tmp_path_factory.mktemp("mpi") / "hole.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": pts[:, 0] + pts[:, 1] ** 2}))
    return path


@pytest.mark.parametrize("n, case", [(2, "blunt_fin"), (3, "tunnels")])
def test_ranks_render_one_process_s_image(n, case, tunnels, data_dir, tmp_path, device_spec, dev):
    """2 ranks on Blunt Fin, 3 (oversubscribed on 2 cores) on a mesh with a tunnel: the EXR rank 0 wrote is
    bitwise the image of one process; the ranks' rays add up to the frame's."""
    if case == "blunt_fin":
        bf = data_dir / "blunt_fin"
        mesh_args = [str(bf / "bluntfinxyz.bin"), "--q", str(bf / "bluntfinq.bin")]
        mesh = vfray.load(mesh_args[0], q=mesh_args[2])
    else:
        mesh_args = [str(tunnels), "--view", "iso"]
        mesh = vfray.load(tunnels)
    out = tmp_path / "o.exr"
    r = _mpirun(n, [*mesh_args, "--width", "72", "--height", "56", "-o", str(out), "--stats", str(tmp_path / "s.json"),
                    "--device", device_spec, "--quiet"])
    assert r.returncode == 0, r.stderr
    view = "iso" if case == "tunnels" else "auto"
    one = vfray.render(mesh, vfray.Camera.view(mesh, view, 72, 56), device=dev)
    assert np.array_equal(read_exr(out), one.rgba)
    st = json.loads((tmp_path / "s.json").read_text())
    assert [d["rank"] for d in st["devices"]] == list(range(n))
    assert sum(d["rays"] for d in st["devices"]) == st["rays"] == one.stats["rays"] and st["lost_rays"] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.exr", "s.json"]   # no temporaries left


@pytest.mark.parametrize("fault, line, code", [
    ("1:raise", r"vfray: rank 1: RuntimeError: injected fault", 1),
    ("0:raise", r"vfray: rank 0: RuntimeError: injected fault", 1),
    ("1:hang", r"vfray: rank 1: silent for \d+ s in a frame \(--mpi-timeout 2\)", 1),
    ("1:exit", None, None),
])
def test_failures_end_the_job_and_leave_no_output(tunnels, tmp_path, device_spec, fault, line, code):
    """An exception on a worker or on rank 0: rank 0's one line, exit 1, no file at all; a silent rank:
    reported after --mpi-timeout; a rank killed outright: the job ends non-zero (the launcher kills the
    others with SIGKILL, so only temporaries may remain, never the output)."""
    out = tmp_path / "o.exr"
    r = _mpirun(2, [str(tunnels), "--width", "40", "--height", "40", "-o", str(out), "--png", str(tmp_path / "o.png"),
                    "--device", device_spec, "--quiet", "--mpi-timeout", "2"], env={"VFRAY_MPI_FAULT": fault})
    assert r.returncode != 0
    assert not out.exists() and not (tmp_path / "o.png").exists()
    if line is not None:
        ours = [x for x in r.stderr.splitlines() if x.startswith("vfray:")]
        assert len(ours) == 1 and re.match(line, ours[0]), r.stderr
        assert r.returncode == code and not list(tmp_path.iterdir())
