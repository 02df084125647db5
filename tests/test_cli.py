"""The command line end to end: outputs, stats keys, errors as one line, no partial files."""

import json
import subprocess
import sys

import meshio
import numpy as np
import pytest

import meshgen
from vfray.cli import main
from vfray.output import read_exr

STATS_KEYS = {"device", "scheduler", "width", "height", "timings_s", "rays", "segments", "cell_steps",
              "steps_per_s", "lost_rays", "mesh", "device_mesh_bytes"}
TIMING_KEYS = {"load", "preprocess", "build", "visible_faces", "scan", "traverse", "readback", "total"}
MESH_KEYS = {"points", "tets", "boundary_faces", "inverted_fixed", "degenerate"}


@pytest.fixture(scope="module")
def small_vtu(tmp_path_factory):
    pts, tets = meshgen.grid_mesh(3, 3, 3)
    s = pts[:, 0] + pts[:, 1] ** 2
    path = tmp_path_factory.mktemp("mesh") / "grid.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": s}))
    return path


def run(args, capsys):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_render_writes_exr_png_stats(small_vtu, tmp_path, capsys, device_spec):
    exr, png, st = tmp_path / "o.exr", tmp_path / "o.png", tmp_path / "s.json"
    code, _, err = run(["render", small_vtu, "-o", exr, "--png", png, "--stats", st, "--width", 32, "--height", 24,
                        "--repeat", 2, "--device", device_spec], capsys)
    assert code == 0, err
    img = read_exr(exr)
    assert img.shape == (24, 32, 4) and img.dtype == np.float32
    assert img[..., 3].max() > 0.05 and np.all(img[..., 3] <= 1) and np.all(img[..., :3] >= 0)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    stats = json.loads(st.read_text())
    assert STATS_KEYS <= set(stats)
    assert TIMING_KEYS <= set(stats["timings_s"])
    assert MESH_KEYS <= set(stats["mesh"])
    assert stats["mesh"]["tets"] == 162 and stats["lost_rays"] == 0 and stats["repeat"] == 2
    assert stats["rays"] == int(np.count_nonzero(img[..., 3] > 0))


def test_every_scheduler_from_the_command_line(small_vtu, tmp_path, capsys, device_spec):
    images = {}
    for sched in ("ray", "pixlist", "face", "tile"):
        out = tmp_path / f"{sched}.exr"
        code, _, err = run(["render", small_vtu, "-o", out, "--width", 20, "--height", 20, "--scheduler", sched,
                            "--face-cache", "hash", "--device", device_spec, "--quiet"], capsys)
        assert code == 0, err
        images[sched] = read_exr(out)
    for sched, img in images.items():
        assert np.abs(img - images["ray"]).max() <= 1e-5, sched


def test_scheduler_help(capsys):
    code, out, _ = run(["render", "x.vtu", "--scheduler", "help"], capsys)
    assert code == 0
    for name in ("ray", "pixlist", "face", "tile"):
        assert f"{name}:" in out


@pytest.mark.parametrize("args,code,needle", [
    (["render", "{m}", "--scheduler", "nope"], 2, "unknown scheduler 'nope'"),
    (["render", "{m}", "--scheduler", "face", "--tiles", "4"], 2, "unknown option(s) tiles"),
    (["render", "{m}", "--device", "no-such-device"], 1, "unknown device 'no-such-device'"),
    (["render", "{m}", "--fov", "190"], 1, "--fov must lie in (0, 180)"),
    (["render", "{m}", "--width", "0"], 2, "argument --width: must be a positive integer, not 0"),
    (["render", "{m}", "--height", "-3"], 2, "argument --height: must be a positive integer, not -3"),
    (["render", "{m}", "--repeat", "0"], 2, "argument --repeat: must be a positive integer, not 0"),
    (["render", "{m}", "--max-steps", "0"], 2, "argument --max-steps: must be a positive integer"),
    (["render", "{m}", "--ortho", "0"], 2, "argument --ortho: must be a positive number"),
    (["render", "{m}", "--eye", "1", "1", "1", "--center", "1", "1", "1"], 1, "--eye equals --center"),
    (["render", "{m}", "--eye", "0", "0", "5", "--center", "0", "0", "0", "--up", "0", "0", "1"], 1, "parallel"),
    (["render", "{m}", "-o", "/nonexistent/dir/x.exr"], 1, "output folder does not exist"),
    (["render", "{m}", "--bogus-flag"], 2, "unrecognized arguments"),
])
def test_errors_are_one_line(small_vtu, tmp_path, capsys, device_spec, args, code, needle):
    args = [a.replace("{m}", str(small_vtu)) for a in args]
    if "--device" not in args:  # every error but the unknown device's, on the suite's device
        args += ["--device", device_spec]
    if "-o" not in args:
        args += ["-o", str(tmp_path / "x.exr")]
    got, _, err = run(args, capsys)
    assert got == code
    assert err.startswith("vfray: ") and needle in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*.exr")) and not list(tmp_path.glob(".*"))  # nothing written, not even a temp


def test_bad_tf_is_an_error_naming_the_entry(small_vtu, tmp_path, capsys, device_spec):
    tf = tmp_path / "tf.json"
    tf.write_text(json.dumps({"color": [[0, 1, 0, 0], [1, 0, 1, 0]], "extinction": [[0, 1], [1, -2]]}))
    code, _, err = run(["render", small_vtu, "--tf", tf, "-o", tmp_path / "x.exr", "--device", device_spec], capsys)
    assert code == 1 and "'extinction' entry 1 is negative" in err


def test_nothing_in_view_writes_empty_image(small_vtu, tmp_path, capsys, device_spec):
    out = tmp_path / "e.exr"
    code, _, err = run(["render", small_vtu, "-o", out, "--eye", "50", "0", "5", "--center", "50", "0", "0",
                        "--ortho", "1", "--width", 8, "--height", 8, "--device", device_spec], capsys)
    assert code == 0 and "nothing of the mesh is in view" in err
    assert np.all(read_exr(out) == 0)


def test_version(capsys):
    import vfray

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"vfray {vfray.__version__}"


def test_devices_and_module_entry(capsys):
    code, out, _ = run(["devices"], capsys)
    assert code == 0 and "0:0" in out
    p = subprocess.run([sys.executable, "-m", "vfray", "devices"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "0:0" in p.stdout


def test_info_says_what_the_mesh_is(tmp_path, capsys, dev):
    """`vfray info`: points, cells by type, the split, bounds, array ranges, the preprocessing's counts and the
    device memory the mesh would take (the bytes a Pipeline of it really uploads), as text and as JSON."""
    from helpers import hex_block
    from vfray.mesh import load_tet_mesh
    from vfray.pipeline import Pipeline

    pts, hexes = hex_block(3, 2, 2, seed=1)
    s = pts[:, 0] - 2 * pts[:, 2]
    path = tmp_path / "block.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("hexahedron", hexes)], point_data={"f": s, "g": 3 * s}))
    code, out, _ = run(["info", path, "--json"], capsys)
    assert code == 0
    d = json.loads(out)
    tm = load_tet_mesh(path)
    assert d["points_in"] == len(pts) and d["cells_in"] == {"hexahedron": len(hexes)}
    assert d["split"] == {"hexahedron": len(hexes)} and d["tets_in"] == d["prepared"]["tets"] == len(tm.tets)
    assert d["point_arrays"] == {"f": {"min": s.min(), "max": s.max()}, "g": {"min": 3 * s.min(), "max": 3 * s.max()}}
    assert np.allclose(d["bounds"], [pts.min(axis=0), pts.max(axis=0)])
    assert d["prepared"]["boundary_faces"] == len(tm.boundary)
    assert d["device_mesh_bytes"]["total"] == Pipeline(tm, dev).device_mesh_bytes
    code, text, _ = run(["info", path, "--precision", "double"], capsys)
    assert code == 0 and f"{len(hexes)} hexahedron" in text and "device memory (double)" in text
    assert "f [" in text and "g [" in text
    code, _, err = run(["info", tmp_path / "missing.vtu"], capsys)
    assert code != 0 and len(err.strip().splitlines()) == 1


def test_progress_is_tqdm_on_a_terminal_and_lines_in_a_log():
    """A terminal gets tqdm's one-line bar (label, count); a stream that is not a terminal gets nothing, or with
    notes whole lines for a log; --quiet (enabled=False) nothing at all."""
    import io

    from vfray.progress import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty, log = Tty(), io.StringIO()
    for stream, notes in ((tty, False), (log, True)):
        bar = Progress("render", 40, stream=stream, delay=0.0, notes=notes, unit="rows")
        for k in range(0, 41, 8):
            bar.update(k, text=f"band at {k}")
            bar.note(f"band at {k}")
        bar.close()
    assert "vfray: render" in tty.getvalue() and "40/40" in tty.getvalue() and "rows" in tty.getvalue()
    assert "\r" in tty.getvalue() and "band at 40" in tty.getvalue()
    lines = log.getvalue().splitlines()
    assert len(lines) == 6 and lines[-1].startswith("vfray: render [40/40] band at 40") and "\r" not in log.getvalue()
    quiet = Tty()
    bar = Progress("render", 10, stream=quiet, enabled=False, delay=0.0)
    bar.update(10)
    bar.close()
    assert quiet.getvalue() == ""
