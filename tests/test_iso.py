"""Exact isosurfaces (cl/vf_iso.h, `--iso`): layers where each ray's segment crosses an isovalue of the tet's
linear field, composited in depth order with the volume in front of and behind them.

Checked against the analytic answer of a plane isosurface, the float64 reference (tests/reference_features.py,
the same model) and, for watertightness, isovalues exactly at the vertex values of a lattice: every ray
through it crosses such a surface once, whatever vertex, edge or face it passes through."""

import numpy as np
import pytest

import reference
import vfray
from helpers import hex_block, reference_image, wavy_box_scene
from vfray import tf as tfmod
from vfray.camera import Camera
from vfray.errors import UsageError
from vfray.options import RenderOptions
from vfray.readers.cells import split_hexahedra

TOL = 2e-4


def _box(n=4, field=lambda p: p[:, 0], seed=3, scale=None):
    pts, hexes = hex_block(n, n, n, seed=seed)
    pts = pts / n if scale is None else pts * scale
    return vfray.Mesh.from_arrays(pts, split_hexahedra(hexes), field(pts))


def _tf(c=(0.2, 0.4, 0.9), tau=0.8, lo=-1.0, hi=5.0):
    return tfmod.TransferFunction(np.array([[lo, *c], [hi, *c]]), np.array([[lo, tau], [hi, tau]]))


@pytest.mark.parametrize("scheduler", ["ray@1", "tile"])
def test_a_plane_isosurface_is_the_analytic_answer(dev, scheduler):
    """s = x seen along -x: the volume in front of x = V integrated, then the opaque layer, lit head-on."""
    name, _, packet = scheduler.partition("@")
    kw = {"packet": int(packet)} if packet else {}
    V, tau, cv, ci = 0.37, 0.8, np.array([0.2, 0.4, 0.9]), np.array([1.0, 0.5, 0.0])
    cam = Camera(eye=(5.0, 0.5, 0.5), center=(0.5, 0.5, 0.5), up=(0, 0, 1), width=20, height=20, ortho=0.4)
    img = vfray.render(_box(), cam, _tf(cv, tau), iso=V, iso_color=tuple(ci), device=dev, scheduler=name, **kw)
    front = 1 - np.exp(-tau * (1 - V))
    expect = np.array([*(cv * front + (1 - front) * ci), 1.0])
    assert float(np.abs(img.rgba - expect).max()) <= TOL


@pytest.mark.parametrize("fov", [None, 35])
def test_isosurfaces_match_the_float64_reference(dev, fov):
    mesh, tm, tf, cam = wavy_box_scene(5, (0.4, 2.0, 0.6), fov)
    gold, plane = (1.0, 0.8, 0.1), (1.0, 0.2, 0.0, 0.7)
    cases = [({"iso": (0.45,)}, reference.Features(iso=(reference.Iso(0.45),))),
             ({"iso": (0.2, 0.8), "iso_opacity": 0.5, "iso_color": gold},
              reference.Features(iso=(reference.Iso(0.2, 0.5, gold), reference.Iso(0.8, 0.5, gold)))),
             ({"iso": (0.6,), "iso_opacity": 0.7, "shade": True, "clip": [plane]},
              reference.Features(iso=(reference.Iso(0.6, 0.7),), shade=reference.Shade(), clip=(plane,)))]
    for opts, features in cases:
        img = vfray.render(mesh, cam, tf, device=dev, **opts)
        ref = reference_image(tm, cam, tf.to_dict(), features=features)
        assert float(np.abs(img.rgba - ref).max()) <= TOL, opts
        assert float(np.abs(ref - reference_image(tm, cam, tf.to_dict())).max()) > 0.05   # the layer shows


def _crossed_once(dev, view, fov=None, field=lambda p: p[:, 0], value=2.0, size=48):
    mesh = _box(4, seed=9, scale=1.0, field=field)   # vertices at integers 0..4
    clear = tfmod.TransferFunction(np.array([[-9.0, 1, 1, 1], [9.0, 1, 1, 1]]), np.array([[-9.0, 0.0], [9.0, 0.0]]))
    c = np.array([2.0, 2.0, 2.0])
    kw = dict(ortho=3.2) if fov is None else dict(fov=fov)
    up = (0, 1, 0) if abs(view[0]) + abs(view[1]) == 0 else (0, 0, 1)
    cam = Camera(eye=c + np.array(view), center=c, up=up, width=size, height=size, **kw)
    return vfray.render(mesh, cam, clear, iso=value, iso_opacity=0.5, iso_color=(1, 1, 1), device=dev)


@pytest.mark.parametrize("view", [(7.3, 3.1, 5.2), (9.0, 0.0, 0.0), (6.0, 6.0, 6.0)])
def test_isovalues_at_vertex_values_are_crossed_once(dev, view):
    """A lattice whose field is its x coordinate, an isovalue exactly at a column of vertices, a clear volume and
    a half-transparent layer: every ray from one side to the other has alpha 0.5 exactly, the others 0."""
    img = _crossed_once(dev, view)
    a = img.rgba[..., 3]
    crossed = np.abs(a - 0.5) < 1e-6
    assert np.all(crossed | (a == 0)), f"{np.count_nonzero(~(crossed | (a == 0)))} rays crossed 0 or 2+ times"
    assert np.count_nonzero(crossed) > 200 and img.stats["lost_rays"] == 0


SWEEP_VIEWS = [(9.0, 0.0, 0.0), (0.0, 9.0, 0.0), (0.0, 0.0, 9.0), (6.0, 6.0, 0.0), (6.0, 0.0, 6.0), (6.0, 6.0, 6.0),
               (5.0, -5.0, 5.0), (7.3, 3.1, 5.2), (3.0, 9.0, 1e-7), (9.0, 1e-9, 1e-9)]


@pytest.mark.slow
@pytest.mark.parametrize("fov", [None, 25, 70])
@pytest.mark.parametrize("view", SWEEP_VIEWS)
@pytest.mark.parametrize("field", ["x", "x+y", "x+y+z"])
def test_watertight_sweep_over_degenerate_views(dev, view, fov, field):
    """The tie rule over views along the lattice's axes, face diagonals and body diagonals, orthographic and
    perspective, for fields whose isovalue passes through vertices, edges and faces: 0 rays lost or doubled."""
    grad = {"x": (1, 0, 0), "x+y": (1, 1, 0), "x+y+z": (1, 1, 1)}[field]
    f = lambda p: p @ np.asarray(grad, np.float64)   # noqa: E731
    img = _crossed_once(dev, view, fov, f, 2.0 * sum(grad), size=64)
    a = img.rgba[..., 3]
    bad = ~((np.abs(a - 0.5) < 1e-6) | (a == 0))
    assert not bad.any(), f"{int(bad.sum())} rays crossed 0 or 2+ times"
    assert img.stats["lost_rays"] == 0
    if abs(np.dot(view, grad)) > 1e-3 * np.linalg.norm(view):   # else the eye (or every ray) lies in the level
        assert np.count_nonzero(a) > 100                          # set through the centre: nothing crosses it


def test_iso_options_are_checked(dev):
    o = RenderOptions.of(iso=[0.5, 1.25], iso_opacity=0.3)
    assert o.iso == (0.5, 1.25) and o.defines()["VF_ISO"] and RenderOptions.of(iso=2).iso == (2.0,)
    assert o.argv()[o.argv().index("--iso"):] == ["--iso", "0.5,1.25", "--iso-opacity", "0.3"]
    with pytest.raises(UsageError, match="at most 8"):
        RenderOptions.of(iso=list(range(9)))
    with pytest.raises(UsageError, match="iso_opacity must lie in"):
        RenderOptions.of(iso=1, iso_opacity=0)
    with pytest.raises(UsageError, match="give iso=V"):
        RenderOptions.of(iso_color=(1, 0, 0))
    pts, hexes = hex_block(2, 2, 2)
    cells = vfray.Mesh.from_arrays(pts, split_hexahedra(hexes), cell_scalar=np.arange(48.0))
    with pytest.raises(UsageError, match="iso needs point data"):
        vfray.render(cells, iso=3.0, device=dev)


def test_the_command_line_draws_isosurfaces(tmp_path, device_spec):
    import meshio

    from vfray.cli import main
    from vfray.output import read_exr

    pts, hexes = hex_block(4, 4, 4)
    meshio.write(str(tmp_path / "box.vtu"), meshio.Mesh(pts / 4, [("tetra", split_hexahedra(hexes))],
                                                         point_data={"f": pts[:, 0] / 4}))
    out = tmp_path / "i.exr"
    assert main(["render", str(tmp_path / "box.vtu"), "--scalar", "f", "--eye", "5", "0.5", "0.5", "--center",
                 "0.5", "0.5", "0.5", "--up", "0", "0", "1", "--ortho", "0.4", "--width", "16", "--height", "16",
                 "--iso", "0.37", "--iso-color", "1", "0.5", "0", "--shade", "--device", device_spec, "-o", str(out),
                 "--quiet"]) == 0
    assert float(read_exr(out)[..., 3].min()) == pytest.approx(1.0, abs=1e-6)   # the opaque layer, every pixel


def test_light_and_cuts_together_in_double_precision_and_with_aovs(dev):
    """Every feature at once in float64 kernels, with the AOVs: the float64 reference to 1e-6, the depth AOV
    still the first entry into the mesh (clips and layers do not move it), on two queues of the device too."""
    if not dev.has_fp64:
        pytest.skip("the device has no cl_khr_fp64: float64 kernels cannot build (the float32 tests cover it)")
    mesh, tm, tf, cam = wavy_box_scene(3, (0.5, 2.5, 0.8), 30)
    plane = (1.0, 0.2, 0.0, 0.7)
    opts = dict(iso=(0.6,), iso_opacity=0.7, shade=True, clip=[plane], aov=("depth",))
    img = vfray.render(mesh, cam, tf, device=dev, precision="double", **opts)
    features = reference.Features(iso=(reference.Iso(0.6, 0.7),), shade=reference.Shade(), clip=(plane,))
    ref = reference_image(mesh.prepared("double"), cam, tf.to_dict(), features=features)
    assert float(np.abs(img.rgba - ref).max()) <= 1e-6
    plain = vfray.render(mesh, cam, tf, device=dev, precision="double", aov=("depth",))
    assert np.array_equal(img.depth, plain.depth)
    look = {k: v for k, v in opts.items() if k != "aov"}
    two = vfray.render(mesh, cam, tf, device=[dev, dev], **look)   # two queues of the device, each a share of rows
    assert np.array_equal(two.rgba, vfray.render(mesh, cam, tf, device=dev, **look).rgba)


@pytest.mark.parametrize("fov", [None, 30])
def test_the_hit_aov_is_the_exact_crossing(dev, fov):
    """`hit`: the depth of the first opaque hit, against the float64 reference's exact crossing (1e-5 of the
    extent), over the same pixels; `depth` keeps its meaning (the first entry into the mesh)."""
    mesh, tm, tf, cam = wavy_box_scene(6, (0.3, 1.0, 0.4), fov)
    img = vfray.render(mesh, cam, tf, iso=(0.55,), aov=("depth", "hit"), device=dev)
    rgba, depth, hit = reference_image(tm, cam, tf.to_dict(), features=reference.Features(iso=(reference.Iso(0.55),)),
                                       aov=True)
    assert float(np.abs(img.rgba - rgba).max()) <= TOL
    seen = np.isfinite(hit)
    assert 0 < seen.sum() < seen.size and np.array_equal(np.isfinite(img.hit), seen)
    assert float(np.abs(img.hit[seen] - hit[seen]).max()) <= 1e-5 * np.sqrt(3)
    assert np.array_equal(img.depth, vfray.render(mesh, cam, tf, aov=("depth",), device=dev).depth)
    assert float(np.abs(img.depth[np.isfinite(depth)] - depth[np.isfinite(depth)]).max()) <= 1e-5 * np.sqrt(3)
