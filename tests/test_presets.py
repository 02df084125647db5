"""Transfer-function presets (vfray.presets: TransferFunction.preset, --cmap/--range/--opacity/--unit-distance):
the colormap's knots, ParaView's opacity per unit distance against the analytic slab, the opacity modes."""

import matplotlib
import meshio
import numpy as np
import pytest

import meshgen
import vfray
from vfray import presets
from vfray.cli import main


def _cube():
    pts, tets = meshgen.grid_mesh(3, 3, 3)
    return vfray.Mesh.from_arrays(pts, tets, pts[:, 0] + pts[:, 1] + pts[:, 2])


def test_colormap_knots_are_matplotlib_s():
    mesh = _cube()
    tf = vfray.TransferFunction.preset("magma", mesh)
    assert len(tf.color) == presets.MAX_KNOTS <= 32
    lo, hi = mesh.prepared().scalar_range
    np.testing.assert_allclose(tf.color[[0, -1], 0], [lo, hi])
    u = (tf.color[:, 0] - lo) / (hi - lo)
    np.testing.assert_allclose(tf.color[:, 1:], np.asarray(matplotlib.colormaps["magma"](u))[:, :3], atol=1e-12)
    tf = vfray.TransferFunction.preset("viridis", mesh, range=(0.5, 2.0))
    np.testing.assert_allclose(tf.color[[0, -1], 0], [0.5, 2.0])


def test_opacity_per_unit_distance_is_paraview_s(dev):
    """Flat opacity o per unit distance D: a ray through a slab of thickness L keeps (1 - o)^(L / D), exactly
    (ParaView's definition); the unit cube seen along z, L = 1."""
    mesh = _cube()
    tf = vfray.TransferFunction.preset("gray", mesh, opacity="flat", unit_distance=0.1)
    np.testing.assert_allclose(tf.extinction[:, 1], -np.log(1 - presets.FLAT) / 0.1)
    cam = vfray.Camera(eye=(0.5, 0.5, 3.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=16, height=16, ortho=0.4)
    img = vfray.render(mesh, cam, tf, device=dev)
    expect = 1 - (1 - presets.FLAT) ** (1.0 / 0.1)
    assert np.abs(img.rgba[..., 3] - expect).max() <= 1e-5, (img.rgba[..., 3].min(), img.rgba[..., 3].max(), expect)
    # the default unit distance is the average cell's size: the diagonal over the cube root of the cells
    tm = mesh.prepared()
    assert presets.unit_distance(tm) == pytest.approx(np.sqrt(3) / len(tm.tets) ** (1 / 3))


def test_opacity_modes():
    mesh = _cube()
    lo, hi = mesh.prepared().scalar_range
    d = presets.unit_distance(mesh.prepared())
    ramp = vfray.TransferFunction.preset("viridis", mesh)
    np.testing.assert_allclose(ramp.extinction, [[lo, 0.0], [hi, -np.log(1 - presets.RAMP_TOP) / d]])
    peaks = vfray.TransferFunction.preset("viridis", mesh, opacity="peaks:1,2")
    s, tau = peaks.extinction[:, 0], peaks.extinction[:, 1]
    half = 0.5 * presets.PEAK_WIDTH * (hi - lo)
    for v in (1.0, 2.0):
        k = int(np.flatnonzero(np.isclose(s, v))[0])
        assert tau[k] == pytest.approx(-np.log(1 - presets.PEAK) / d)
        assert np.isclose(s[k - 1], v - half) and np.isclose(s[k + 1], v + half) and tau[k - 1] == tau[k + 1] == 0
    assert np.all(np.diff(s) >= 0)
    for bad, match in (("peaks:1,1.05", "overlap"), ("peaks:9", "outside the range"), ("peaks:x", "numbers"),
                       ("cone", "ramp, flat or peaks")):
        with pytest.raises(vfray.UsageError, match=match):
            vfray.TransferFunction.preset("viridis", mesh, opacity=bad)
    with pytest.raises(vfray.UsageError, match="unknown colormap 'nosuch'"):
        vfray.TransferFunction.preset("nosuch", mesh)
    with pytest.raises(vfray.UsageError, match="LO < HI"):
        vfray.TransferFunction.preset("viridis", mesh, range=(2, 1))


def test_the_command_line_s_preset_options(tmp_path, capsys, device_spec):
    pts, tets = meshgen.grid_mesh(2, 2, 2)
    path = tmp_path / "m.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": pts[:, 0]}))
    base = ["render", str(path), "-o", str(tmp_path / "o.exr"), "--width", "8", "--height", "8", "--device",
            device_spec, "--quiet"]
    preset = ["--cmap", "plasma", "--range", "0", "1", "--opacity", "peaks:0.5", "--unit-distance", "0.2"]
    assert main(base + preset) == 0
    tfp = tmp_path / "tf.json"
    tfp.write_text('{"color": [[0, 1, 1, 1]], "extinction": [[0, 1]]}')
    capsys.readouterr()
    assert main(base + ["--tf", str(tfp), "--cmap", "plasma"]) == 2
    assert "--tf is a whole transfer function" in capsys.readouterr().err
    assert main(base + ["--unit-distance", "-1"]) == 2


def test_the_default_tf_is_viridis_with_a_ramp_through_the_mean_chord():
    """The default: viridis over the scalar range (32 knots), opacity 0 at the bottom rising, per ParaView's
    unit distance D, to the top value that makes a ray through the mean chord absorb 90 %; the chord of a
    plate 1 x 1 x 0.1 seen from +z (its default view) is 0.1."""
    pts, tets = meshgen.grid_mesh(4, 4, 2)
    pts[:, 2] *= 0.1
    mesh = vfray.Mesh.from_arrays(pts, tets, pts[:, 0])
    tm = mesh.prepared()
    assert vfray.views.auto_view(tm) == "+z"
    assert presets.mean_chord(tm) == pytest.approx(0.1, rel=0.03)
    d = presets.unit_distance(tm)
    top = presets.default_top(tm)
    assert top == pytest.approx(1 - 0.1 ** (d / presets.mean_chord(tm)), rel=1e-12)
    tf = vfray.TransferFunction.default(mesh)
    np.testing.assert_allclose(tf.color, vfray.TransferFunction.preset("viridis", mesh).color)
    np.testing.assert_allclose(tf.extinction, [[0.0, 0.0], [1.0, -np.log1p(-top) / d]], rtol=1e-12)
    # through the chord at the top of the range: 90 % absorbed
    assert 1 - np.exp(-tf.extinction[-1, 1] * presets.mean_chord(tm)) == pytest.approx(presets.DEFAULT_ALPHA)


def test_default_renders_of_the_datasets_are_neither_opaque_nor_empty(dev):
    """The rule for a first picture, on the four datasets in their default view (96 x 96): at least a
    third of the covered pixels have an alpha between 0.05 and 0.95."""
    for name in ("blunt_fin", "lox_post", "combustor", "slac_pillbox"):
        mesh = vfray.datasets.load(name)
        a = vfray.render(mesh, vfray.Camera.view(mesh, "auto", 96, 96), device=dev).rgba[..., 3]
        covered = a > 1e-4
        mid = ((a >= 0.05) & (a <= 0.95) & covered).sum() / covered.sum()
        assert covered.sum() > 100 and mid >= 1 / 3, (name, mid)   # the pillbox: a sliver 7 px wide
