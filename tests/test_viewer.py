"""`vfray view`'s layers without a browser: the view state (camera verbs, every page value checked, the TF it
renders, the command line that reproduces its frame bitwise), the frame source's render thread (latest wins,
coarse then full, errors reported, a clean stop), the scalar swapped in place, the command line's flags."""

import dataclasses
import math
import pathlib
import threading
import time
import types

import meshio
import numpy as np
import pytest

import meshgen
import vfray
from vfray import blocks
from vfray.cli import build_parser, main
from vfray.output import read_exr
from vfray.scene import MeshSource
from vfray.viewer import state as vstate
from vfray.viewer.frames import FrameSource
from vfray.viewer.state import ViewError, ViewState


@pytest.fixture(scope="module")
def hole(tmp_path_factory):
    """A block with a hole, two point arrays and a cell array, as a file (the command line reads it back)."""
    pts, tets = meshgen.block_with_hole(6, 3)
    path = tmp_path_factory.mktemp("view") / "hole.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)],
                                        point_data={"f": np.sin(3 * pts[:, 0]) + pts[:, 1], "g": pts[:, 2] ** 2},
                                        cell_data={"c": [np.arange(len(tets), dtype=np.float64)]}))
    return path


@pytest.fixture
def state(hole):
    source = MeshSource(str(hole), scalar="f")
    mesh = source.load()
    return ViewState.for_mesh(source, mesh.prepared(), width=40, height=32, arrays=vstate.array_names(mesh.raw))


def test_camera_verbs_move_the_view_and_reset_returns(state):
    home = state.camera
    state.orbit(10, -4).pan(3, 2).zoom(2.0)
    assert not np.allclose(state.camera.eye, home.eye) and state.camera.ortho == pytest.approx(home.ortho / 2)
    assert state.magnification() == pytest.approx(2.0)
    state.reset()
    assert np.array_equal(state.camera.eye, home.eye) and state.camera.ortho == home.ortho


def test_zoom_and_size_are_clamped_and_bad_values_refused(state):
    state.zoom(1e9)
    assert state.magnification() == pytest.approx(vstate.MAX_ZOOM)
    state.size(1, 1e6)
    assert (state.camera.width, state.camera.height) == (vstate.MIN_SIZE, vstate.MAX_SIZE)
    version = state.version
    for bad in (float("nan"), float("inf"), "x", -2.0, 0.0):
        with pytest.raises(ViewError, match="zoom"):
            state.zoom(bad)
    with pytest.raises(ViewError, match="drag must be finite"):
        state.orbit(float("nan"), 0)
    with pytest.raises(ViewError, match="unknown view 'top'"):
        state.view("top", None)
    assert state.version == version   # refused: nothing changed


def test_projection_keeps_the_framing(state):
    half = state.camera.ortho
    state.projection(True, 30.0)
    cam = state.camera
    assert cam.fov == 30.0 and cam.ortho is None
    dist = float(np.linalg.norm(cam.center - cam.eye))
    assert math.tan(math.radians(15.0)) * dist == pytest.approx(half)
    state.projection(False)
    assert state.camera.ortho == pytest.approx(half) and state.camera.fov is None


def test_tf_nodes_are_clamped_sorted_and_mapped_to_extinction(state):
    lo, hi = state.range
    state.set_color_nodes([[hi + 5, [2.0, 0.5, -1.0]], [lo - 5, 0.1, 0.2, 0.3]])
    assert state.color.tolist() == [[lo, 0.1, 0.2, 0.3], [hi, 1.0, 0.5, 0.0]]
    state.set_opacity_nodes([[hi, 3.0], [lo, -1.0]])
    assert state.opacity.tolist() == [[lo, 0.0], [hi, vstate.MAX_OPACITY]]
    state.set_unit_distance(0.5)
    tf = state.transfer_function()
    assert tf.extinction[:, 1] == pytest.approx([0.0, -math.log(1 - vstate.MAX_OPACITY) / 0.5])


@pytest.mark.parametrize("nodes, message", [
    ([], "non-empty"), ("x", "non-empty"), ([[0.0, float("nan")]], "opacity node 0 must be finite"),
    ([[0.0, 1.0, 2.0]], r"must be \[s, o\]"), ([[0.0, 0.1]] * 300, "at most 256"), ([5], "must be a list")])
def test_bad_opacity_nodes_are_refused_with_a_message(state, nodes, message):
    before = state.opacity.copy()
    with pytest.raises(ViewError, match=message):
        state.set_opacity_nodes(nodes)
    assert np.array_equal(state.opacity, before)


def test_bad_colour_nodes_cmap_and_array_are_refused(state):
    with pytest.raises(ViewError, match="colour node 0 must be finite"):
        state.set_color_nodes([[0.0, [float("inf"), 0, 0]]])
    with pytest.raises(ViewError, match=r"must be \[s, \[r, g, b\]\]"):
        state.set_color_nodes([[0.0, [1, 2]]])
    with pytest.raises(ViewError, match="unknown colormap 'nope'"):
        state.set_cmap("nope")
    with pytest.raises(ViewError, match="unknown array 'h'"):
        state.set_array("h", None)
    with pytest.raises(ViewError, match="unit distance must be positive"):
        state.set_unit_distance(0)
    with pytest.raises(ViewError, match="unknown scheduler|scheduler"):
        state.set_options(scheduler="nope")


def test_cmaps_offered_all_resolve(state):
    for name in vstate.CMAPS:
        state.set_cmap(name)
        assert state.color[0, 0] == state.range[0] and state.color[-1, 0] == state.range[1]


def test_array_names_list_point_then_cell_arrays(state):
    assert state.arrays == ("f", "g", "c")


def test_command_line_renders_the_view_bitwise(state, hole, tmp_path, device_spec):
    """The state's `vfray render` line (camera after verbs, edited TF inline, scheduler ray) renders the frame
    the viewer's Renderer renders, bit for bit."""
    state.orbit(7, 3).zoom(1.3).set_cmap("ParaView: Cool to Warm").set_opacity_nodes([[state.range[0], 0.1],
                                                                                      [state.range[1], 0.6]])
    r = vfray.Renderer(state.source.load(), device_spec)
    img = r.render(state.camera, state.transfer_function(), options=state.options)
    out = tmp_path / "cli.exr"
    argv = state.command(str(out), device_spec)
    assert "--scheduler" in argv and argv[argv.index("--scheduler") + 1] == "ray"
    assert main([*argv, "--quiet"]) == 0
    assert np.array_equal(read_exr(out), np.asarray(img.rgba, np.float32))


def test_light_and_cuts_from_the_page_render_as_the_command_line(state, hole, tmp_path, device_spec):
    """The page's shade, isosurface and clip controls: checked, and the `vfray render` line they give renders the
    viewer's frame bit for bit; off again, the options are the plain ones."""
    lo, hi = state.range
    state.set_look(shade=True, iso=0.5 * (lo + hi), clip=0.6)
    assert state.options.shade and state.options.iso == (0.5 * (lo + hi),)
    assert state.options.clip == ((1.0, 0.0, 0.0, 0.6),)
    r = vfray.Renderer(state.source.load(), device_spec)
    img = r.render(state.camera, state.transfer_function(), options=state.options)
    out = tmp_path / "look.exr"
    argv = state.command(str(out), device_spec)
    assert "--shade" in argv and "--iso" in argv and "--clip" in argv
    assert main([*argv, "--quiet"]) == 0
    assert np.array_equal(read_exr(out), np.asarray(img.rgba, np.float32))
    for bad in ({"iso": "nan"}, {"clip": "x"}):
        with pytest.raises(ViewError, match="must be"):
            state.set_look(shade=False, **{"iso": None, "clip": None, **bad})
    state.set_look(shade=False, iso=None, clip=None)
    assert not state.options.shade and state.options.iso == () and state.options.clip == ()
    assert "--shade" not in state.command("x.exr")


def test_scalar_swapped_in_place_renders_as_a_fresh_renderer(state, hole, device_spec):
    mesh = state.source.load()
    r = vfray.Renderer(mesh, device_spec)
    points, tets = r.pipeline.device_mesh.points, r.pipeline.device_mesh.tets
    tet = r.set_scalar("g")
    assert r.pipeline.device_mesh.points is points and r.pipeline.device_mesh.tets is tets   # same buffers
    state.set_array("g", tet)
    a = r.render(state.camera, state.transfer_function(), options=state.options)
    b = vfray.Renderer(mesh.with_scalar("g"), device_spec).render(state.camera, state.transfer_function(),
                                                                   options=state.options)
    assert np.array_equal(a.rgba, b.rgba) and a.stats["scalar"] == "g"
    with pytest.raises(vfray.DeviceError, match="point and cell data use different kernels"):
        r.set_scalar("c")


class _FakeRenderer:
    """Renders a flat grey frame after SECONDS(width) seconds; raises while FAIL is set."""

    def __init__(self, seconds=lambda w: 0.0, fail=False):
        self.seconds, self.fail, self.sizes = seconds, fail, []

    def render(self, camera, tf, options=None, cancel=None):
        self.sizes.append((camera.width, camera.height))
        time.sleep(self.seconds(camera.width))
        if self.fail:
            raise MemoryError("out of device memory")
        rgba = np.full((camera.height, camera.width, 4), 0.5, np.float32)
        return types.SimpleNamespace(rgba=rgba, stats={"rays": camera.width * camera.height})


def _source(renderer, state, **kw):
    got, errors = [], []
    src = FrameSource(lambda: (state.version, renderer, state.camera, None, None), got.append, errors.append, **kw)
    return src, got, errors


def test_frames_coarse_while_interacting_then_one_full_frame(state):
    r = _FakeRenderer(lambda w: 0.002 * w)   # a 40-pixel-wide frame: 80 ms
    src, got, errors = _source(r, state, target_s=0.02, quiet_s=0.05)
    try:
        for _ in range(20):   # a drag: requests faster than frames come
            state.orbit(1, 0)
            src.request(interactive=True)
            time.sleep(0.005)
        assert src.idle(10)
    finally:
        src.stop()
    assert not errors and got[-1].full and got[-1].version == state.version
    assert got[-1].rgb.shape == (32, 40, 3) and got[-1].rgba is not None
    coarse = [f for f in got if not f.full]
    assert coarse and all(f.rgb.shape == (32, 40, 3) for f in coarse)   # shown at the frame's size
    assert min(r.sizes) < (40, 32)                                       # traced coarser
    assert max(f.scale for f in coarse) > 1 and len(got) < 20            # coarser, and requests merged


def test_a_full_frame_overtaken_by_a_drag_is_not_shown(state):
    r = _FakeRenderer(lambda w: 0.3 if w == 40 else 0.0)
    src, got, errors = _source(r, state, quiet_s=0.0)
    try:
        src.request(False)
        time.sleep(0.1)            # the full frame is rendering
        src.request(True)          # the user moves again
        assert src.idle(10)
    finally:
        src.stop()
    assert [f.full for f in got] == [False, True]   # the overtaken full frame dropped, the next one shown


def test_a_render_error_is_reported_and_the_thread_serves_on(state):
    r = _FakeRenderer(fail=True)
    src, got, errors = _source(r, state, quiet_s=0.0)
    try:
        src.request(False)
        assert src.idle(10)
        assert errors == ["MemoryError: out of device memory"] and not got and src.alive
        r.fail = False
        src.request(False)
        assert src.idle(10) and len(got) == 1
    finally:
        src.stop()
    assert not src.alive


def test_stop_ends_the_thread_while_requests_wait(state):
    r = _FakeRenderer(lambda w: 0.05)
    src, _, _ = _source(r, state, quiet_s=10.0)
    src.request(True)
    src.stop()
    assert not src.alive and not [t for t in threading.enumerate() if t.name == "vfray-view-frames"]


def test_view_flags_parse_with_the_render_flags():
    args = build_parser().parse_args(["view", "m.vtu", "--width", "300", "--cmap", "plasma", "--walls",
                                      "--precision", "double", "--no-browser", "--port", "0"])
    assert (args.command, args.width, args.scheduler, args.host, args.no_browser) == \
        ("view", 300, "ray", "127.0.0.1", True)
    assert build_parser().parse_args(["view", "m.vtu", "--scheduler", "tile", "--tiles", "4"]).tiles == 4


def test_view_without_the_extra_is_one_line_naming_it(monkeypatch, capsys, hole):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name.startswith("trame") else
                        real(name, *a))
    assert main(["view", str(hole), "--no-browser"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "vfray[view]" in err and err.startswith("vfray: ")


def _viewer_threads():
    return [t.name for t in threading.enumerate() if t.name.startswith("vfray-view")]


def test_the_server_starts_serves_and_stops_leaving_no_thread(hole, monkeypatch):
    """Without a browser: the page is served on a free port with the secret in the URL (one that starts
    with '-' too: trame parses it), and stop() ends the server and the frame thread."""
    pytest.importorskip("trame", reason="the viewer's packages are not installed (pip install 'vfray[view]')")
    import secrets
    import urllib.request

    monkeypatch.setattr(secrets, "token_urlsafe", lambda n: "-leading-dash-" + "x" * n)
    handle = vfray.view(str(hole), scalar="f", width=48, height=40)
    try:
        assert handle.url.startswith("http://127.0.0.1:") and "secret=-leading-dash-" in handle.url
        with urllib.request.urlopen(handle.url, timeout=30) as reply:
            assert reply.status == 200
        assert handle.viewer.frames.idle(60) and handle.viewer.frames.last is not None   # the first frame
    finally:
        handle.stop()
    assert not handle.viewer.alive and not _viewer_threads()


def test_a_port_in_use_is_one_error_and_no_thread_left(hole):
    pytest.importorskip("trame", reason="the viewer's packages are not installed (pip install 'vfray[view]')")
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(vfray.UsageError, match=f"did not start on 127.0.0.1:{port}"):
            vfray.view(str(hole), scalar="f", width=48, height=40, port=port)
    time.sleep(0.2)
    assert not _viewer_threads()


def test_a_host_off_loopback_warns(hole, monkeypatch):
    from vfray import viewer

    with pytest.warns(UserWarning, match="other machines can reach the page"), pytest.raises(AttributeError):
        viewer.serve(types.SimpleNamespace(), None, None, None, None, host="0.0.0.0")   # stops after the warning


def test_time_steps_swap_in_place_and_reach_the_command_line(device_spec, tmp_path):
    """An Exodus II file's time step: checked, its values written over the device's, the frame bitwise a fresh
    Renderer's at that step, and `--time-step K` in the line that reproduces it."""
    path = str(pathlib.Path(__file__).parent / "data" / "readers" / "blocks_steps.exo")
    source = MeshSource(path, scalar="pressure")
    mesh = source.load()
    r = vfray.Renderer(mesh, device_spec)
    state = ViewState.for_mesh(source, r.tet_mesh, width=24, height=20, time_steps=mesh.raw.info["time_steps"])
    assert state.time_steps == 3 and state.time_step(-1) == 2
    for bad in (3, 1.5, "x", float("nan")):
        with pytest.raises(ViewError, match="time step"):
            state.time_step(bad)
    step0 = dataclasses.replace(source, time_step=0)
    state.set_time_step(0, r.set_values(step0.load()))
    a = r.render(state.camera, state.transfer_function(), options=state.options)
    b = vfray.Renderer(step0.load(), device_spec).render(state.camera, state.transfer_function(),
                                                           options=state.options)
    assert np.array_equal(a.rgba, b.rgba)
    argv = state.command(str(tmp_path / "t.exr"), device_spec)
    assert argv[argv.index("--time-step") + 1] == "0"
    assert main([*argv, "--quiet"]) == 0
    assert np.array_equal(read_exr(tmp_path / "t.exr"), np.asarray(a.rgba, np.float32))


def test_view_scheduler_help_lists_the_registry(capsys):
    assert main(["view", "m.vtu", "--scheduler", "help"]) == 0
    assert "ray" in capsys.readouterr().out


def test_a_full_frame_stops_between_bands_when_cancelled(state, device_spec, monkeypatch):
    """Renderer.render's `cancel` is asked after each band: True stops the frame there (the frame source's full
    frame when the user moves again); a frame never cancelled is the whole frame."""
    r = vfray.Renderer(state.source.load(), device_spec)
    cam = vfray.Camera.view(r.tet_mesh, "iso", 64, 160)
    monkeypatch.setattr(blocks, "DEFAULT_BAND_BYTES", 64 * 32 * 120)   # the default budget: bands of a few rows
    whole = r.render(cam, state.transfer_function(), scheduler="ray")
    assert whole.stats["bands"] > 2, whole.stats["band_rows"]
    asked = []
    with pytest.raises(vfray.parallel.FrameCancelled, match=r"after row \d+ of 160"):
        r.render(cam, state.transfer_function(), scheduler="ray", cancel=lambda: asked.append(1) or len(asked) >= 2)
    assert len(asked) == 2   # two bands, then no more
    assert np.array_equal(r.render(cam, state.transfer_function(), scheduler="ray", cancel=lambda: False).rgba,
                          whole.rgba)
