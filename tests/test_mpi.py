"""`mpiexec -n N vfray render`: image-parallel over MPI ranks (vfray.parallel.mpi), bitwise one process's image; and
every kind of failure ends the job non-zero, with one line from rank 0 and no output."""

import json
import os
import pathlib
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


SLOW = pytest.mark.slow   # the default run keeps one case of each kind: 2 and 3 ranks, image and data modes


@pytest.mark.parametrize("n, case", [(2, "blunt_fin"), pytest.param(3, "tunnels", marks=SLOW)])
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


@pytest.mark.parametrize("fault, line, code, mode", [
    ("1:raise", r"vfray: rank 1: RuntimeError: injected fault", 1, "image"),
    pytest.param("0:raise", r"vfray: rank 0: RuntimeError: injected fault", 1, "image", marks=SLOW),
    ("1:hang", r"vfray: rank 1: silent for \d+ s in a frame \(--mpi-timeout 2\)", 1, "image"),
    ("1:exit", None, None, "image"),
    pytest.param("1:raise", r"vfray: rank 1: RuntimeError: injected fault", 1, "data", marks=SLOW),
    pytest.param("1:hang", r"vfray: rank 1: silent for \d+ s in a frame \(--mpi-timeout 2\)", 1, "data", marks=SLOW),
])
def test_failures_end_the_job_and_leave_no_output(tunnels, tmp_path, device_spec, fault, line, code, mode):
    """An exception on a worker or on rank 0: rank 0's one line, exit 1, no file at all; a silent rank:
    reported after --mpi-timeout; a rank killed outright: the job ends non-zero (the launcher kills the
    others with SIGKILL, so only temporaries may remain, never the output)."""
    out = tmp_path / "o.exr"
    r = _mpirun(2, [str(tunnels), "--width", "40", "--height", "40", "-o", str(out), "--png", str(tmp_path / "o.png"),
                    "--device", device_spec, "--quiet", "--mpi-timeout", "2", "--distribute", mode],
                env={"VFRAY_MPI_FAULT": fault})
    assert r.returncode != 0
    assert not out.exists() and not (tmp_path / "o.png").exists()
    if line is not None:
        ours = [x for x in r.stderr.splitlines() if x.startswith("vfray:")]
        assert len(ours) == 1 and re.match(line, ours[0]), r.stderr
        assert r.returncode == code and not list(tmp_path.iterdir())


@pytest.mark.parametrize("n, case", [pytest.param(2, "blunt_fin", marks=SLOW), (3, "tunnels")])
def test_data_mode_equals_one_process(n, case, tunnels, data_dir, tmp_path, device_spec, dev):
    """--distribute data: rank 0 cuts the mesh into N parts (each rank holds about 1/N of the tets, its part
    alone), the ranks' fragments composited by the blocks' owners: within 1e-5 of one process, no ray lost at
    the seams; on the tunnel mesh in perspective, with a sphere inside whose far limits reach every rank and a
    clip plane every rank cuts its rays with, the volume shaded and a half-transparent isosurface drawn (an
    opaque one ends a ray only in the part that holds it: the ranks behind still walk theirs, so the cell
    steps would no longer be one process's)."""
    import trimesh

    extra = []
    if case == "blunt_fin":
        bf = data_dir / "blunt_fin"
        mesh_args = [str(bf / "bluntfinxyz.bin"), "--q", str(bf / "bluntfinq.bin")]
        mesh = vfray.load(mesh_args[0], q=mesh_args[2])
        cam = vfray.Camera.view(mesh, "auto", 64, 48)
        surface, clip, look = None, (), {}
    else:
        ball = trimesh.creation.icosphere(subdivisions=2, radius=0.15)
        ball.apply_translation((0.5, 0.3, 0.5))
        ball.export(tmp_path / "ball.stl")
        surface, clip = tmp_path / "ball.stl", [(1.0, 0.0, 0.2, 0.7)]
        look = {"shade": True, "iso": 0.6, "iso_opacity": 0.5}
        mesh_args = [str(tunnels), "--view", "iso", "--fov", "35"]
        extra = ["--surface", str(surface), "--clip", "1", "0", "0.2", "0.7", "--shade", "--iso", "0.6",
                 "--iso-opacity", "0.5"]
        mesh = vfray.load(tunnels)
        cam = vfray.Camera.view(mesh, "iso", 64, 48, fov=35.0)
    out = tmp_path / "o.exr"
    r = _mpirun(n, [*mesh_args, *extra, "--width", "64", "--height", "48", "--distribute", "data", "-o", str(out),
                    "--stats", str(tmp_path / "s.json"), "--device", device_spec, "--quiet"])
    assert r.returncode == 0, r.stderr
    one = vfray.render(mesh, cam, device=dev, surface=surface, clip=clip, **look)
    assert np.abs(read_exr(out) - one.rgba).max() < 1e-5
    st = json.loads((tmp_path / "s.json").read_text())
    m = len(mesh.prepared().tets)
    assert st["lost_rays"] == 0 and st["rays"] == one.stats["rays"]
    assert sum(d["tets"] for d in st["devices"]) == m and max(d["tets"] for d in st["devices"]) <= -(-m // n)
    assert st["cell_steps"] == one.stats["cell_steps"]   # every cell step of the one process, once
    whole = one.stats["device_mesh_bytes"]
    assert all(d["device_mesh_bytes"] < 1.6 * whole / n for d in st["devices"])   # about 1/N (seams add faces)


def test_bisection_cuts_through_many_cells():
    """The parts are spatially compact and of equal size; their seams are faces shared across parts."""
    from vfray.parallel import mpi_data

    pts, tets = meshgen.block_with_hole(6, 3)
    tm = vfray.Mesh.from_arrays(pts, tets, pts[:, 0]).prepared()
    cen = tm.positions[tm.tets.astype(np.int64)].mean(axis=1)
    owner = mpi_data.bisect(cen, 3)
    assert np.ptp(np.bincount(owner)) <= 1
    parts = [mpi_data.part_of(tm, np.flatnonzero(owner == r)) for r in range(3)]
    seams = sum(len(p.boundary) for p in parts) - len(tm.boundary)
    assert seams > 50
    for p in parts:   # the same device coordinates and frame for every part
        assert np.array_equal(p.shift, tm.shift) and np.array_equal(p.bounds, tm.bounds)


@pytest.mark.slow
def test_orbit_over_ranks_resumes(tunnels, tmp_path, device_spec, dev):
    """`mpiexec -n 2 vfray orbit`: rank 0 hands out whole frames, both ranks render and write them; each frame
    is bitwise the one-process orbit's; a re-run renders only the frame whose file went missing."""
    args = [MPIEXEC, "-n", "2", sys.executable, "-m", "vfray", "orbit", str(tunnels), "--frames", "5", "--width",
            "32", "--height", "24", "-o", str(tmp_path / "orb"), "--device", device_spec]
    r = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    _assert_orbit_frames(tunnels, tmp_path / "orb", 5, 32, 24, dev)
    (tmp_path / "orb" / "frame_0002.png").unlink()
    r = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "1 rendered, 4 skipped" in r.stderr, r.stderr


@pytest.mark.slow
def test_orbit_with_fewer_frames_than_ranks_shares_each_frame(tunnels, tmp_path, device_spec, dev):
    """2 frames on 3 ranks: each frame's image blocks go over the ranks; the frames are still bitwise."""
    r = subprocess.run([MPIEXEC, "-n", "3", sys.executable, "-m", "vfray", "orbit", str(tunnels), "--frames", "2",
                        "--width", "40", "--height", "36", "-o", str(tmp_path / "orb"), "--device", device_spec,
                        "--quiet"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    _assert_orbit_frames(tunnels, tmp_path / "orb", 2, 40, 36, dev)


def _assert_orbit_frames(path, folder, n, width, height, dev):
    """Every frame of an N-frame orbit of PATH (default view) in FOLDER is bitwise the one-process render."""
    from vfray.orbit import frame_camera

    mesh = vfray.load(path)
    base = vfray.Camera.view(mesh, "auto", width, height)
    for k in range(n):
        one = vfray.render(mesh, frame_camera(base, k, n, 0.0), device=dev).rgba
        assert np.array_equal(read_exr(folder / f"frame_{k:04d}.exr"), one), k


PYTHON_API = """
import sys
import numpy as np
import vfray
from vfray.parallel import mpi

mesh_path, device, mode, out = sys.argv[1:5]
c = mpi.world()
data = mode == "data"
mesh = vfray.load(mesh_path) if c.rank == 0 or not data else None
r = vfray.Renderer(mesh, device, distribute=mode)
cam = vfray.Camera.view(mesh, "iso", 40, 32) if mesh is not None else None
img = r.render(cam)
stats = r.render_to_file(out, cam, repeat=1)
if c.rank == 0:
    np.save(out + ".npy", img.rgba)
    said = f"rank0 {type(img).__name__} {stats['rays']} {len(stats['devices'])}"
else:
    said = f"rank{c.rank} {img} {stats}"
with open(f"{out}.rank{c.rank}.txt", "w") as f:   # one file a rank: their standard outputs interleave
    f.write(said)
"""


@pytest.mark.parametrize("mode", ["image", "data"])
def test_python_api_under_mpiexec(mode, tunnels, tmp_path, device_spec, dev):
    """vfray.Renderer under mpiexec: every call collective, rank 0 gets the Image and the stats (and alone
    writes), the other ranks None; in data mode rank 0 alone holds the mesh (Renderer(None) elsewhere). The
    images are the one process's (bitwise in image mode, within 1e-5 in data mode)."""
    script = tmp_path / "api.py"
    script.write_text(PYTHON_API)
    out = tmp_path / "o.exr"
    r = subprocess.run([MPIEXEC, "-n", "2", sys.executable, str(script), str(tunnels), device_spec, mode, str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    said = [pathlib.Path(f"{out}.rank{k}.txt").read_text() for k in range(2)]
    mesh = vfray.load(tunnels)
    one = vfray.render(mesh, vfray.Camera.view(mesh, "iso", 40, 32), device=dev)
    assert said == [f"rank0 Image {one.stats['rays']} 2", "rank1 None None"], said
    for got in (np.load(str(out) + ".npy"), read_exr(out)):
        diff = np.abs(got - one.rgba).max()
        assert diff == 0 if mode == "image" else diff < 1e-5, diff
