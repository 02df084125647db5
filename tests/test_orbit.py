"""`vfray orbit` and vfray.orbit: each frame is the turned base view bitwise, the frames cover the circle, a re-run
resumes, another orbit is refused, Ctrl-C leaves whole frames, the GIF and MP4 hold every frame."""

import json
import math
import sys

import meshio
import numpy as np
import pytest

import meshgen
import vfray
from vfray import output
from vfray.camera import Camera
from vfray.cli import main
from vfray.orbit import MANIFEST, frame_camera
from vfray.output import read_exr

W, H, N, ELEVATION = 24, 20, 5, 25.0


@pytest.fixture(scope="module")
def mesh_file(tmp_path_factory):
    """A box grid, not square, with a scalar that varies along every axis: no two frames look alike."""
    pts, tets = meshgen.grid_mesh(3, 2, 2, hi=(1.5, 1.0, 0.8))
    path = tmp_path_factory.mktemp("mesh") / "box.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)],
                                        point_data={"f": pts[:, 0] + pts[:, 1] ** 2 + 0.3 * pts[:, 2]}))
    return path


def orbit_cli(mesh_file, out, device_spec, *extra):
    return main(["orbit", str(mesh_file), "--frames", str(N), "-o", str(out), "--width", str(W), "--height", str(H),
                 "--elevation", str(ELEVATION), "--device", device_spec, *map(str, extra)])


def listing(folder):
    """{name: (mtime_ns, bytes)} of every file in FOLDER, hidden ones included."""
    return {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(folder.iterdir())}


def frame_names(n, digits=4):
    return {f"frame_{k:0{digits}d}.{ext}" for k in range(n) for ext in ("exr", "png")}


def test_frame_k_is_the_base_view_turned_360k_over_n(mesh_file, tmp_path, dev):
    """Frame k is Camera.view(...).elevation(e).azimuth(360 k / N), bitwise; frame 0 is the base view itself."""
    mesh = vfray.load(mesh_file)
    renderer = vfray.Renderer(mesh, dev)
    result = vfray.orbit(renderer, tmp_path / "o", N, camera=Camera.view(mesh, "auto", W, H), elevation=ELEVATION)
    assert (result.rendered, result.skipped, result.frames) == (list(range(N)), [], N)
    assert {p.name for p in (tmp_path / "o").iterdir()} == frame_names(N) | {MANIFEST}
    base = Camera.view(mesh, "auto", W, H).elevation(ELEVATION)
    for k in range(N):
        cam = base if k == 0 else base.azimuth(360 * k / N)
        direct = renderer.render(cam).rgba
        assert direct[..., 3].max() > 0.05   # the mesh is in view
        frame = read_exr(tmp_path / "o" / f"frame_{k:04d}.exr")
        assert frame.dtype == direct.dtype and np.array_equal(frame, direct), f"frame {k}"
    # the frames differ from each other (the orbit turns), so the comparison above tells them apart
    first = read_exr(tmp_path / "o" / "frame_0000.exr")
    assert not any(np.array_equal(first, read_exr(tmp_path / "o" / f"frame_{k:04d}.exr")) for k in range(1, N))


def test_n_frames_cover_the_circle():
    """Successive eyes are 360/N apart about the up vector through the centre, at the base's height and distance;
    frame N would be frame 0; a start angle turns frame 0."""
    base = Camera(eye=(1.0, 2.0, 3.0), center=(0.5, -0.25, 0.0), up=(0.0, 0.0, 1.0), width=W, height=H, ortho=1.0)
    base = base.elevation(ELEVATION)
    up = base.up / np.linalg.norm(base.up)
    flat = []
    for k in range(N + 1):
        v = frame_camera(base, k, N).eye - base.center
        assert math.isclose(np.dot(v, up), np.dot(base.eye - base.center, up), rel_tol=1e-12)
        assert math.isclose(np.linalg.norm(v), np.linalg.norm(base.eye - base.center), rel_tol=1e-12)
        flat.append(v - np.dot(v, up) * up)
    turns = [math.degrees(math.atan2(np.dot(np.cross(a, b), up), np.dot(a, b))) for a, b in zip(flat, flat[1:])]
    assert np.allclose(turns, 360 / N, atol=1e-9) and math.isclose(sum(turns), 360, abs_tol=1e-8)
    assert frame_camera(base, 0, N) is base
    assert np.array_equal(frame_camera(base, N, N).eye, base.eye)     # frame N is frame 0, exactly
    assert np.allclose(base.azimuth(360).eye, base.eye, atol=1e-12)   # as the turn by a whole circle would be
    assert np.array_equal(frame_camera(base, 0, N, 30.0).eye, base.azimuth(30.0).eye)
    assert np.array_equal(frame_camera(base, 2, N, 30.0).eye, base.azimuth(30.0 + 720 / N).eye)


def test_rerun_resumes_rendering_only_missing_frames(mesh_file, tmp_path, capsys, device_spec):
    out = tmp_path / "o"
    assert orbit_cli(mesh_file, out, device_spec) == 0
    err = capsys.readouterr().err
    assert f"{N} rendered, 0 skipped" in err and "s per frame" in err and str(out) in err
    before = listing(out)
    (out / "frame_0002.png").unlink()
    assert orbit_cli(mesh_file, out, device_spec) == 0
    err = capsys.readouterr().err
    assert f"resuming the orbit in {out}: {N - 1} of {N} frames already there" in err
    assert f"1 rendered, {N - 1} skipped" in err
    after = listing(out)
    assert set(after) == set(before)
    changed = {name for name in before if after[name][0] != before[name][0]}
    assert changed == {"frame_0002.exr", "frame_0002.png"}   # the manifest too is left alone
    assert after["frame_0002.exr"][1] == before["frame_0002.exr"][1]   # the same frame again, byte for byte


def test_another_orbit_in_the_folder_is_refused(mesh_file, tmp_path, capsys, device_spec):
    out = tmp_path / "o"
    assert orbit_cli(mesh_file, out, device_spec) == 0
    capsys.readouterr()
    before = listing(out)
    code = orbit_cli(mesh_file, out, device_spec, "--azimuth", 10)
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1, err
    assert "holds another orbit (different azimuth)" in err and "--restart" in err
    assert listing(out) == before
    # --restart replaces it, and a smaller count leaves none of the old frames behind
    code = main(["orbit", str(mesh_file), "--frames", "3", "-o", str(out), "--width", str(W), "--height", str(H),
                 "--device", device_spec, "--restart"])
    assert code == 0
    assert {p.name for p in out.iterdir()} == frame_names(3) | {MANIFEST}
    assert json.loads((out / MANIFEST).read_text())["frames"] == 3


def test_ctrl_c_leaves_whole_frames_and_resumes(mesh_file, tmp_path, capsys, device_spec, monkeypatch):
    """A KeyboardInterrupt while the third frame is being written leaves the first two frames whole, the manifest,
    and nothing else; the same command then renders the other three."""
    write, streams = output.ImageStreams.write, []

    def interrupting(self, row0, rows, extras=None):
        if not any(s is self for s in streams):   # the frames' streams kept: a freed one's id could come again
            streams.append(self)
        if len(streams) == 3:
            raise KeyboardInterrupt
        return write(self, row0, rows, extras)

    monkeypatch.setattr(output.ImageStreams, "write", interrupting)
    out = tmp_path / "o"
    assert orbit_cli(mesh_file, out, device_spec) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (f"vfray: interrupted: 2 of {N} frames are in {out}; run the same orbit again to render the "
                       f"other {N - 2}")
    assert {p.name for p in out.iterdir()} == frame_names(2) | {MANIFEST}   # no temporaries (hidden or not)
    monkeypatch.setattr(output.ImageStreams, "write", write)
    assert orbit_cli(mesh_file, out, device_spec) == 0
    assert f"{N - 2} rendered, 2 skipped" in capsys.readouterr().err
    assert {p.name for p in out.iterdir()} == frame_names(N) | {MANIFEST}


def test_gif_has_every_frame(mesh_file, tmp_path, capsys, device_spec):
    from PIL import Image

    gif = tmp_path / "orbit.gif"
    assert orbit_cli(mesh_file, tmp_path / "o", device_spec, "--gif", gif, "--fps", 10) == 0
    assert str(gif) in capsys.readouterr().err
    with Image.open(gif) as im:
        assert (im.n_frames, im.size, im.info["loop"], im.info["duration"]) == (N, (W, H), 0, 100)
        im.seek(N - 1)
        last = np.asarray(im.convert("RGB"))
    png = np.asarray(Image.open(tmp_path / "o" / f"frame_{N - 1:04d}.png").convert("RGB"))
    assert np.abs(last.astype(int) - png).max() < 64   # GIF's 256 colours are near the PNG's
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_mp4_pads_odd_sizes_to_even(mesh_file, tmp_path, capsys, device_spec):
    ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="MP4 needs the optional imageio-ffmpeg (vfray[movie])")
    mp4 = tmp_path / "orbit.mp4"
    code = main(["orbit", str(mesh_file), "--frames", "4", "-o", str(tmp_path / "o"), "--width", "23", "--height",
                 "19", "--device", device_spec, "--mp4", str(mp4), "--quiet"])
    assert code == 0 and capsys.readouterr().err == ""
    frames = ffmpeg.read_frames(str(mp4))
    meta = next(frames)
    assert meta["size"] == (24, 20) and meta["codec"] == "h264" and sum(1 for _ in frames) == 4


def test_missing_movie_extra_is_one_line_before_any_work(mesh_file, tmp_path, capsys, device_spec, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio", None)   # import imageio raises ImportError
    code = orbit_cli(mesh_file, tmp_path / "o", device_spec, "--gif", tmp_path / "o.gif")
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1 and "pip install 'vfray[movie]'" in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("frames", ["0", "-3", "two"])
def test_frames_must_be_a_positive_integer(mesh_file, tmp_path, capsys, frames):
    code = main(["orbit", str(mesh_file), "--frames", frames, "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--frames" in err
    assert not (tmp_path / "o").exists()


def test_frames_split_by_index(mesh_file, tmp_path, dev):
    """Orbit.render takes any frame indices (the seam for spreading an orbit over devices): odd frames, then
    even ones, make the same files as one run."""
    from vfray.orbit import Orbit

    mesh = vfray.load(mesh_file)
    renderer = vfray.Renderer(mesh, dev)
    cam = Camera.view(mesh, "+x", W, H, fov=40)
    whole = vfray.orbit(renderer, tmp_path / "whole", N, camera=cam, elevation=-10, azimuth=15)
    o = Orbit(renderer, tmp_path / "split", N, cam, None, elevation=-10, azimuth=15)
    assert o.start() == list(range(N))
    o.render(range(1, N, 2))
    assert {p.name for p in o.directory.iterdir()} == {MANIFEST} | {n for n in frame_names(N) if int(n[6:10]) % 2}
    assert o.start() == list(range(0, N, 2))   # the same orbit: the frames left
    o.render(o.start())
    for name in frame_names(N) | {MANIFEST}:
        assert (o.directory / name).read_bytes() == (whole.directory / name).read_bytes(), name
