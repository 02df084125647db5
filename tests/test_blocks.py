"""Image blocks (frames of any size): banded frames are bitwise one launch's, the EXR and PNG
streamed band by band read back as written, budgets too small fail before any output, and a 16K frame
stays within its memory bound (--runslow)."""

import dataclasses
import json
import subprocess
import sys

import meshio
import numpy as np
import pytest

import meshgen
from helpers import configs
from vfray import blocks, output
from vfray import tf as tfmod
from vfray.camera import Camera
from vfray.cli import main
from vfray.errors import BudgetError, UsageError
from vfray.exr import ScanlineWriter
from vfray.mesh import from_arrays
from vfray.pipeline import Pipeline
from vfray.schedulers import create

W, H = 45, 83   # H is no multiple of 16: the last band is short
CAMERAS = [
    dict(eye=(2.2, 1.7, 2.9), center=(0.45, 0.5, 0.55), up=(0.1, 1, 0), ortho=0.9),
    dict(eye=(0.4, 0.55, 0.6), center=(1.0, 0.8, 0.3), up=(0, 1, 0), fov=80.0),  # eye inside the mesh
]


@pytest.fixture(scope="module")
def scene(dev):
    rng = np.random.default_rng(7)
    pts, tets = meshgen.random_delaunay(rng, 60)
    s = np.sin(3 * pts[:, 0]) + pts[:, 1] * pts[:, 2] * 2
    tf = tfmod.from_dict(meshgen.random_tf(rng, float(s.min()), float(s.max()), 4, 5, 6.0))
    return Pipeline(from_arrays(pts, tets, s), dev), tf


def limit(plan, band_bytes):
    """PLAN's budget as a --max-memory leaving BAND_BYTES to a band would make it for a fresh renderer (its
    frame buffers not yet grown by the one-launch frame)."""
    b = plan.planner.budget
    plan.planner.budget = dataclasses.replace(b, total=b.held + b.fixed + band_bytes, ceiling=0, peak_pixels=0,
                                              peak_frags=0)


def banded(renderer, cam, tf, sched, band_bytes, *, patch=None):
    """The frame rendered in bands under a budget leaving BAND_BYTES to a band; (image, stats)."""
    plan = renderer.plan(cam, tf, sched)
    limit(plan, band_bytes)
    if patch:
        patch(plan.planner)
    image = np.full((cam.height, cam.width, 4), np.nan, np.float32)
    rows_seen = []

    def sink(row0, rows, extra=None):
        assert row0 == sum(rows_seen)                  # in order, each band whole, once
        rows_seen.append(len(rows))
        image[row0:row0 + len(rows)] = rows

    res = renderer.render_bands(plan, sink)
    assert rows_seen == res.stats["band_rows"] and sum(rows_seen) == cam.height
    assert all(r % 16 == 0 for r in rows_seen[:-1])
    return image, res.stats


# a band of ~30 rows of this frame and its fragments (~2 a pixel), at the pipeline's own bytes per fragment (a
# scheduler's footprint adds to them: its bands are only smaller)
PIXEL = blocks.PIXEL_BYTES + blocks.HOST_PIXEL_BYTES * (1 + blocks.SINK_BANDS)   # a band's, device and host
BAND_BYTES = W * 30 * PIXEL + W * 30 * 2 * (
    blocks.FRAGMENT_BYTES)


@pytest.mark.parametrize("sched,cache", configs())
def test_bands_are_bitwise_one_launch(scene, sched, cache):
    renderer, tf = scene
    for kw in CAMERAS:
        cam = Camera(width=W, height=H, **kw)
        one = renderer.render(cam, tf, create(sched, face_cache=cache))
        assert one.stats["bands"] == 1
        image, st = banded(renderer, cam, tf, create(sched, face_cache=cache), BAND_BYTES)
        assert st["bands"] >= 3, st["band_rows"]
        assert np.array_equal(image, one.image), f"max difference {np.nanmax(np.abs(image - one.image))}"
        for k in ("rays", "segments", "cell_steps", "lost_rays", "visible_faces", "max_depth_complexity"):
            assert st[k] == one.stats[k], k
        assert st["lost_rays"] == 0


def test_a_band_too_dense_is_split_and_redone(scene):
    """A planner that underestimates the fragments plans bands too tall: their scan splits them,
    and no band reaches the sink twice or in part."""
    renderer, tf = scene
    cam = Camera(width=W, height=H, **CAMERAS[1])
    one = renderer.render(cam, tf, create("ray"))

    splits = []

    def underestimate(planner):
        planner.ratio = 0.01
        planner.observe = lambda *a: None
        split = planner.split
        planner.split = lambda *a: splits.append(a) or split(*a)

    image, st = banded(renderer, cam, tf, create("ray"), BAND_BYTES, patch=underestimate)
    assert splits and st["band_splits"] == len(splits) and st["bands"] >= 3, (splits, st["band_rows"])
    assert np.array_equal(image, one.image)


def test_done_bands_hold_no_buffers(scene, monkeypatch):
    """What the frame keeps of each band rendered holds no device buffer and, without keep_work, no view of the
    band's per-unit arrays: else a pooled buffer a later band outgrows stays allocated (on a CPU device,
    resident) until the frame ends."""
    import pyopencl as cl

    from vfray import stats

    renderer, tf = scene
    kept = []
    frame_statistics = stats.frame_statistics
    monkeypatch.setattr(stats, "frame_statistics", lambda plan, bands, *a: kept.extend(bands)
                        or frame_statistics(plan, bands, *a))
    cam = Camera(width=W, height=H, **CAMERAS[0])
    plan = renderer.plan(cam, tf, create("ray"))
    limit(plan, BAND_BYTES)
    renderer.render_bands(plan, lambda *a: None, keep_work=False)
    assert len(kept) >= 3

    def held(obj):
        if isinstance(obj, cl.MemoryObject):
            yield obj
        elif dataclasses.is_dataclass(obj):
            for f in dataclasses.fields(obj):
                yield from held(getattr(obj, f.name))
    assert not [m for band in kept for m in held(band)]
    assert all(a.base is None for band in kept for a in (band.work.cell_steps, band.work.pixels))


def test_a_frame_whose_16_rows_cannot_fit_fails_before_any_band(scene):
    """Pixel buffers that fit but fragments that do not, even in 16 rows: the plan says so, the bytes
    needed and available, before any band is traversed."""
    renderer, tf = scene
    cam = Camera(width=W, height=H, **CAMERAS[1])
    plan = renderer.plan(cam, tf, create("ray"))
    limit(plan, W * 16 * PIXEL + 10 * blocks.FRAGMENT_BYTES)
    with pytest.raises(BudgetError, match=rf"a band of 16 rows needs \d+ bytes \({W}x16 pixels, \d+ ray segments"):
        renderer.check_bands(plan)


def test_planner_rows_and_split():
    budget = blocks.Budget(total=10**6, held=0, fixed=0, device_limit=10**9, alloc_limit=10**9)
    per_row = 100 * (blocks.PIXEL_BYTES + blocks.HOST_PIXEL_BYTES * (1 + blocks.SINK_BANDS))
    assert sum(budget.pixel_bytes) * 100 == per_row
    p = blocks.BandPlanner(budget, 100, 1000, np.zeros(1000, np.int64))
    rows = p.next_rows(0)
    assert rows % 16 == 0 and rows * per_row <= 10**6 < (rows + 16) * per_row
    assert p.next_rows(1000 - 7) == 7                       # the frame's last rows
    assert p.split(0, 64, 0) == 32 and p.split(0, 40, 0) == 16
    with pytest.raises(BudgetError, match="a band of 16 rows needs"):
        p.split(0, 16, 10**6)
    with pytest.raises(BudgetError, match=r"needs \d+ bytes .* 1000 available"):
        blocks.BandPlanner(dataclasses.replace(budget, total=1000), 100, 1000, np.zeros(1000, np.int64))
    # device buffers grown for 320 rows stay: 320 x 100 x 28 bytes; the 104,000 left hold 32 rows' host bytes
    # (16 a pixel, twice: the band before may still be with the writer)
    budget.grown(100 * 320, 0)
    assert p.next_rows(0) == 32


def test_aov_buffers_are_in_the_band_budget():
    """The AOVs' buffers count: per pixel a depth and steps on the device, those, the fragment count and the
    depth's world-unit copy on the host; per fragment its steps. The same budget gives bands fewer rows."""
    plain = blocks.Budget(total=10**6, held=0, fixed=0, device_limit=10**9, alloc_limit=10**9)
    aov, double = dataclasses.replace(plain, aov=True), dataclasses.replace(plain, aov=True, real_bytes=8)
    twice = 1 + blocks.SINK_BANDS   # the host's bytes: the band before may still be with the writer
    assert np.subtract(aov.pixel_bytes, plain.pixel_bytes).tolist() == [4 + 4, (2 * 4 + 8 + 4) * twice]
    assert np.subtract(double.pixel_bytes, dataclasses.replace(plain, real_bytes=8).pixel_bytes).tolist() == \
        [8 + 4, (2 * 8 + 8 + 4) * twice]
    assert aov.fragment_bytes == plain.fragment_bytes + 4
    rows = [blocks.BandPlanner(b, 100, 1000, np.zeros(1000, np.int64)).next_rows(0) for b in (plain, aov)]
    assert rows[1] < rows[0] and rows[1] * 100 * sum(aov.pixel_bytes) <= 10**6


def test_default_budget_is_a_band_per_device_within_the_free_share(monkeypatch):
    monkeypatch.setattr(blocks, "free_share", lambda device: 10**10)
    band = blocks.DEFAULT_BAND_BYTES
    assert blocks.default_budget(None, 10**8) == (10**8 + band, 10**10)
    assert blocks.default_budget(None, 10**8, workers=3) == (10**8 + 3 * band, 10**10)
    assert blocks.default_budget(None, 10**10 - band // 2) == (10**10, 10**10)   # never past the free share


def test_a_default_budget_makes_room_for_a_dense_band_up_to_its_ceiling():
    budget = blocks.Budget(total=10**6, held=0, fixed=0, device_limit=10**9, alloc_limit=10**9, ceiling=10**7)
    frags = 10**6 // blocks.FRAGMENT_BYTES             # 16 rows and these fragments need more than 10^6 bytes
    need = int(budget.band_bytes(100, 16, frags))
    assert not budget.fits(100, 16, frags) and 10**6 < need <= 10**7
    assert budget.make_room(100, 16, frags) and budget.total == need
    assert not budget.make_room(100, 16, 10 * frags) and budget.total == need    # past the ceiling: no room
    fixed = blocks.Budget(total=10**6, held=0, fixed=0, device_limit=10**9, alloc_limit=10**9)   # --max-memory
    assert not fixed.make_room(100, 16, frags) and fixed.total == 10**6
    with pytest.raises(BudgetError, match="10000000 available"):   # what could have been had, not the band share
        blocks.BandPlanner(budget, 100, 1000, np.full(1000, 10**9 // 16, np.int64)).split(0, 16, 10 * frags)


def test_a_frame_denser_than_the_default_band_share_renders(scene, monkeypatch):
    """Without --max-memory the frame is cut to a band's share per device; a 16-row band that needs more gets
    it from the free memory, and the image is still one launch's."""
    renderer, tf = scene
    cam = Camera(width=W, height=H, **CAMERAS[1])
    one = renderer.render(cam, tf, create("ray"))
    monkeypatch.setattr(blocks, "DEFAULT_BAND_BYTES", 1000)   # below a 16-row band's pixel buffers
    plan = renderer.plan(cam, tf, create("ray"))
    b = plan.planner.budget
    assert b.total > b.held + b.fixed + 1000 and b.total < b.ceiling
    image = np.full((H, W, 4), np.nan, np.float32)
    res = renderer.render_bands(plan, lambda row0, rows, extra=None: image.__setitem__(slice(row0, row0 + len(rows)),
                                                                                       rows))
    assert res.stats["bands"] >= 3 and np.array_equal(image, one.image)


def test_fragment_bound_counts_box_widths_per_row():
    bound = blocks.fragment_bound(np.array([[0, 1, 5, 3], [2, 2, 4, 6], [0, 0, 9, 0]]), 5)
    assert list(bound) == [0, 5, 7, 2, 2]


@pytest.mark.parametrize("text,n", [("1.5G", 3 << 29), ("800M", 800 << 20), ("64k", 64 << 10), ("2GiB", 2 << 30),
                                    ("1000000", 10**6), (" 3 MB ", 3 << 20)])
def test_parse_size(text, n):
    assert blocks.parse_size(text) == n


@pytest.mark.parametrize("text", ["", "abc", "1.5X", "-1G", "0", "1e9", "G"])
def test_parse_size_errors(text):
    with pytest.raises(UsageError):
        blocks.parse_size(text)


def test_exr_written_in_bands_reads_back(tmp_path):
    import OpenEXR

    rng = np.random.default_rng(3)
    img = rng.random((H, W, 4)).astype(np.float32)
    img[:20] = 0            # a run of zeros: chunks deflate well, others are stored raw
    attrs = {"software": "vfray", "vfray_a_long_attribute_name_of_40_chars": "x"}
    with output.ImageStreams(tmp_path / "b.exr", W, H, attrs) as out:
        for r0, r1 in ((0, 16), (16, 48), (48, 80), (80, H)):
            out.write(r0, img[r0:r1])
    with OpenEXR.File(str(tmp_path / "b.exr")) as f:
        assert np.array_equal(np.asarray(f.channels()["RGBA"].pixels), img)
        assert f.header()["software"] == "vfray" and f.header()["vfray_a_long_attribute_name_of_40_chars"] == "x"
        assert f.header()["compression"] == OpenEXR.ZIP_COMPRESSION
    with open(tmp_path / "odd.exr", "wb") as f:    # rows in any grouping: short groups wait for their chunk
        w = ScanlineWriter(f, W, H)
        for r0 in range(0, H, 7):
            w.write(img[r0:r0 + 7])
        w.close()
    assert np.array_equal(output.read_exr(tmp_path / "odd.exr"), img)


def test_png_streamed_equals_the_whole_image(tmp_path, monkeypatch):
    from PIL import Image  # Pillow: a dependency of matplotlib

    img = np.random.default_rng(4).random((H, W, 4)).astype(np.float32) * 1.2
    output.write_png(tmp_path / "whole.png", img)
    monkeypatch.setattr(output, "PNG_SLICE_PIXELS", 100)   # several sRGB passes and IDAT chunks per band
    with output.ImageStreams(None, W, H, png=tmp_path / "bands.png") as out:
        out.write(0, img[:32])
        out.write(32, img[32:])
    whole, bands = (np.asarray(Image.open(tmp_path / n)) for n in ("whole.png", "bands.png"))
    assert np.array_equal(whole, output.to_srgb8(img)) and np.array_equal(bands, whole)


def test_png_of_a_whole_image_is_pillows(tmp_path):
    """An image that comes whole is encoded by Pillow, with PNG's row filters: a smooth gradient takes a
    fraction of the unfiltered stream a banded frame gets, and decodes to the same pixels."""
    from PIL import Image

    y, x = np.mgrid[0:200, 0:300] / 300
    img = np.stack([x, y, x * y, np.ones_like(x)], -1).astype(np.float32)
    output.write_png(tmp_path / "whole.png", img)
    with output.ImageStreams(None, 300, 200, png=tmp_path / "bands.png") as out:
        out.write(0, img[:100])
        out.write(100, img[100:])
    sizes = [(tmp_path / n).stat().st_size for n in ("whole.png", "bands.png")]
    assert sizes[0] < 0.2 * sizes[1], sizes
    assert np.array_equal(np.asarray(Image.open(tmp_path / "whole.png")), output.to_srgb8(img))


def test_streams_leave_nothing_on_failure(tmp_path):
    img = np.zeros((H, W, 4), np.float32)
    with pytest.raises(RuntimeError):
        with output.ImageStreams(tmp_path / "x.exr", W, H, png=tmp_path / "x.png") as out:
            out.write(0, img[:16])
            raise RuntimeError("render failed mid-frame")
    with pytest.raises(ValueError, match="16 of the image's 83 rows"):
        with output.ImageStreams(tmp_path / "y.exr", W, H) as out:
            out.write(0, img[:16])
    assert not list(tmp_path.iterdir())


@pytest.fixture(scope="module")
def small_vtu(tmp_path_factory):
    pts, tets = meshgen.grid_mesh(3, 3, 3)
    path = tmp_path_factory.mktemp("mesh") / "grid.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": pts[:, 0] + pts[:, 1] ** 2}))
    return path


def test_no_fit_fails_before_any_output(small_vtu, tmp_path, capsys, device_spec):
    out = tmp_path / "o.exr"
    code = main(["render", str(small_vtu), "-o", str(out), "--png", str(tmp_path / "o.png"),
                 "--stats", str(tmp_path / "s.json"), "--max-memory", "1M", "--device", device_spec])
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1, err
    assert "needs" in err and "1048576 available" in err
    assert not list(tmp_path.iterdir())                     # nothing written, not even a temporary


def test_max_memory_errors_are_one_line(small_vtu, tmp_path, capsys):
    code = main(["render", str(small_vtu), "-o", str(tmp_path / "o.exr"), "--max-memory", "lots"])
    err = capsys.readouterr().err
    assert code == 2 and err.strip() == "vfray: --max-memory must be a size such as 1.5G, 800M or 1000000 ('lots')"
    assert not list(tmp_path.iterdir())


def test_cli_bands_write_the_one_launch_files(small_vtu, tmp_path, device_spec):
    """`vfray render` under a --max-memory that leaves room for about a third of the frame writes, band by
    band, the EXR and PNG of one launch (fresh processes: the memory held before the bands is alike)."""
    from PIL import Image  # Pillow: a dependency of matplotlib

    def render(tag, *extra):
        out = tmp_path / tag
        cmd = [sys.executable, "-m", "vfray", "render", str(small_vtu), "--width", "1024", "--height", "1000",
               "-o", str(out.with_suffix(".exr")), "--png", str(out.with_suffix(".png")),
               "--stats", str(out.with_suffix(".json")), "--device", device_spec, "--quiet", *extra]
        r = subprocess.run(cmd, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        return json.loads(out.with_suffix(".json").read_text())

    one = render("one")
    assert one["bands"] == 1
    frame = one["width"] * one["height"] * PIXEL + one["segments"] * (
        blocks.FRAGMENT_BYTES)
    st = render("bands", "--max-memory", str(one["memory_held"] + frame // 3))
    assert 3 <= st["bands"] <= 6, st["band_rows"]
    assert np.array_equal(output.read_exr(tmp_path / "one.exr"), output.read_exr(tmp_path / "bands.exr"))
    assert np.array_equal(*(np.asarray(Image.open(tmp_path / f"{t}.png")) for t in ("one", "bands")))
    assert (st["rays"], st["segments"], st["cell_steps"]) == (one["rays"], one["segments"], one["cell_steps"])


@pytest.mark.slow
@pytest.mark.parametrize("max_memory,bound", [("1.5G", 1.5 * 2**30), (None, 2e9)])
def test_16k_frame_within_its_memory_bound(small_vtu, tmp_path, device_spec, max_memory, bound):
    """A 16384 x 16384 frame: under --max-memory 1.5G the child's peak resident set stays within that budget
    (1.5 GiB), and without it (the default: a band's share per device, vfray.blocks.default_budget) below
    2e9 bytes, on the runtime at hand."""
    cmd = [sys.executable, "-m", "vfray", "render", str(small_vtu), "--width", "16384", "--height", "16384",
           "-o", str(tmp_path / "big.exr"), "--png", str(tmp_path / "big.png"), "--stats", str(tmp_path / "s.json"),
           "--device", device_spec, "--quiet", *(["--max-memory", max_memory] if max_memory else [])]
    # a fresh parent, so that RUSAGE_CHILDREN sees this child only
    probe = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
             "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024); sys.exit(r.returncode)")
    r = subprocess.run([sys.executable, "-c", probe, *cmd], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    maxrss = int(r.stdout.split()[-1])
    st = json.loads((tmp_path / "s.json").read_text())
    print(f"16K frame, --max-memory {max_memory}: {st['bands']} bands, budget {st['max_memory']} bytes, peak RSS "
          f"{maxrss} bytes, total {st['timings_s']['total']:.1f} s, write {st['timings_s']['write']:.1f} s")
    assert maxrss <= min(bound, st["max_memory"]), f"peak resident set {maxrss} bytes, budget {st['max_memory']}"
    assert st["bands"] > 1 and st["lost_rays"] == 0 and st["rays"] > 0
    assert (tmp_path / "big.png").read_bytes()[16:24] == (16384).to_bytes(4, "big") * 2   # IHDR width, height
