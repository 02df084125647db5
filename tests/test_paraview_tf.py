"""ParaView colormap presets as transfer functions (vfray.paraview: TransferFunction.from_paraview, `--tf FILE`):
RGB knots as they are, the other colour spaces and the opacity curve against VTK's own functions, the unit
distance, --range, picking a preset by name, the errors, and the command line end to end."""

import json

import matplotlib
import meshio
import numpy as np
import pytest

import meshgen
import vfray
from vfray import paraview, presets
from vfray.api import as_tf
from vfray.cli import main

COOL_TO_WARM = [0, 0.231373, 0.298039, 0.752941, 0.5, 0.865, 0.865, 0.865, 1, 0.705882, 0.0156863, 0.14902]
COLOR_ATOL = 1e-2    # resampled colours against VTK's (measured: at most 5e-3 on these presets, mostly 2e-3)
OPACITY_ATOL = 2e-2  # resampled opacity against VTK's (measured: 1.1e-2 beside an opacity of 1, else 4e-3)


def _cube(scale=1.0):
    pts, tets = meshgen.grid_mesh(3, 3, 3)
    return vfray.Mesh.from_arrays(pts, tets, scale * (pts[:, 0] + pts[:, 1] + pts[:, 2]))


def _write(tmp_path, doc, name="preset.json"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def _table(rows, xs):
    return np.stack([np.interp(xs, rows[:, 0], rows[:, k]) for k in range(1, rows.shape[1])], axis=1)


def _vtk_color(rgb_points, space, hsv_wrap=False):
    ctk = pytest.importorskip("vtkmodules.vtkRenderingCore")
    ctf = ctk.vtkColorTransferFunction()
    ctf.SetAllowDuplicateScalars(1)   # ParaView's colour functions keep a repeated x (a step)
    getattr(ctf, {"HSV": "SetColorSpaceToHSV", "Lab": "SetColorSpaceToLab", "Diverging": "SetColorSpaceToDiverging",
                  "Step": "SetColorSpaceToStep", "RGB": "SetColorSpaceToRGB",
                  "Lab/CIEDE2000": "SetColorSpaceToLabCIEDE2000"}[space])()
    ctf.SetHSVWrap(int(hsv_wrap))
    for row in np.reshape(rgb_points, (-1, 4)):
        ctf.AddRGBPoint(*map(float, row))
    return ctf


def _off_nodes(lo, hi, nodes, n=1000):
    """n sample positions over [lo, hi] none of which is a node (where a step has two values)."""
    xs = np.linspace(lo, hi, n)
    return xs[np.min(np.abs(xs[:, None] - np.asarray(nodes)[None, :]), axis=1) > 1e-9]


def test_rgb_preset_knots_as_they_are_and_opacity_per_unit_distance():
    points = [0.0, 0.0, 0.5, 0.0, 0.4, 0.3, 0.5, 0.0, 1.0, 0.9, 0.5, 0.0]
    doc = [{"Name": "Mine", "ColorSpace": "RGB", "RGBPoints": COOL_TO_WARM, "Points": points, "NanColor": [1, 1, 0],
            "Creator": "me", "DefaultMap": True}]
    tf = vfray.TransferFunction.from_paraview(doc, unit_distance=0.25)
    np.testing.assert_array_equal(tf.color, np.reshape(COOL_TO_WARM, (-1, 4)))
    o = np.reshape(points, (-1, 4))
    at = tf.evaluate(o[:, 0])[:, 3]
    np.testing.assert_allclose(at, -np.log(1 - o[:, 1]) / 0.25, rtol=1e-12)   # tau = -ln(1 - o) / D at the points
    # between them ParaView's opacity is linear in o: tau follows -ln(1 - o(x)) / D (resampled), o within 1e-3
    xs = np.linspace(0, 1, 997)
    o_back = 1 - np.exp(-tf.evaluate(xs)[:, 3] * 0.25)
    assert np.abs(o_back - np.interp(xs, o[:, 0], o[:, 1])).max() <= 1.5e-3
    assert len(tf.extinction) <= presets.MAX_KNOTS
    # the default unit distance is the mesh's average cell size; no Points: --opacity ramp over the colours' range
    mesh = _cube()
    d = presets.unit_distance(mesh.prepared())
    tf = vfray.TransferFunction.from_paraview([{"RGBPoints": COOL_TO_WARM}], mesh)
    np.testing.assert_allclose(tf.extinction, [[0.0, 0.0], [1.0, -np.log(1 - presets.RAMP_TOP) / d]])


@pytest.mark.parametrize("space, rgb_points, wrap", [
    ("HSV", [0, 1, 0, 0, 0.3, 1, 1, 0.2, 1, 0.1, 0.2, 0.9], False),
    ("HSV", [0, 1, 0, 0, 1, 0.9, 0.1, 0.8], False),        # red to magenta: the long way round ...
    ("HSV", [0, 1, 0, 0, 1, 0.9, 0.1, 0.8], True),         # ... and with HSVWrap, the short one
    ("Lab", [0, 0, 0, 0.35, 0.4, 0.2, 0.8, 0.3, 0.5, 0.9, 0.9, 0.2, 0.5, 0.1, 0.1, 0.1, 1, 1, 0, 0], False),
    ("Diverging", COOL_TO_WARM, False),
    ("Diverging", [-1, 0.2, 0.3, 0.8, 3, 0.7, 0.05, 0.15], False),   # white put between two saturated ends
    ("Diverging", np.column_stack([np.linspace(0, 1, 256),
                                   matplotlib.colormaps["inferno"](np.linspace(0, 1, 256))[:, :3]]).ravel(), False),
    ("Step", [0, 1, 0, 0, 0.3, 0, 1, 0, 0.7, 0, 0, 1, 1, 1, 1, 1], False),
    ("RGB", np.column_stack([np.linspace(0, 1, 100),
                             matplotlib.colormaps["viridis"](np.linspace(0, 1, 100))[:, :3]]).ravel(), False),
])
def test_color_spaces_agree_with_vtk(space, rgb_points, wrap):
    ctf = _vtk_color(rgb_points, space, wrap)
    doc = {"ColorSpace": space, "RGBPoints": [float(v) for v in rgb_points], "HSVWrap": wrap}
    tf = vfray.TransferFunction.from_paraview(doc, unit_distance=1.0)
    nodes = np.reshape(rgb_points, (-1, 4))[:, 0]
    lo, hi = nodes.min(), nodes.max()
    xs = _off_nodes(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), nodes)
    ref = np.array([ctf.GetColor(float(x)) for x in xs])
    err = np.abs(_table(tf.color, xs) - ref).max()
    assert err <= (1e-12 if space == "Step" else COLOR_ATOL), err
    assert len(tf.color) <= presets.MAX_KNOTS
    assert np.all(np.diff(tf.color[:, 0]) >= 0)


def test_lab_ciede2000_is_vtk_s_path():
    pytest.importorskip("vtkmodules")
    rgb_points = [0, 0, 0, 1, 0.6, 0.9, 0.9, 0.2, 1, 1, 0, 0]
    ctf = _vtk_color(rgb_points, "Lab/CIEDE2000")
    tf = vfray.TransferFunction.from_paraview({"ColorSpace": "Lab/CIEDE2000", "RGBPoints": rgb_points},
                                              unit_distance=1.0)
    xs = np.linspace(0, 1, 1000)
    ref = np.empty(3 * len(xs))
    ctf.GetTable(0.0, 1.0, len(xs), ref)   # at these xs; one call, as VTK finds each CIEDE2000 path once per call
    assert np.abs(_table(tf.color, xs) - ref.reshape(-1, 3)).max() <= COLOR_ATOL
    assert len(tf.color) <= presets.MAX_KNOTS


def test_opacity_midpoint_and_sharpness_agree_with_vtk():
    cdm = pytest.importorskip("vtkmodules.vtkCommonDataModel")
    points = [0, 0.1, 0.3, 0.5, 0.4, 0.8, 0.7, 0.9, 1, 0.2, 0.5, 0.2, 1.5, 1.0, 0.5, 0.0, 2, 0.0, 0.5, 0.0]
    pwf = cdm.vtkPiecewiseFunction()
    for row in np.reshape(points, (-1, 4)):
        pwf.AddPoint(*map(float, row))
    d = 0.3
    tf = vfray.TransferFunction.from_paraview({"RGBPoints": [0, 1, 1, 1, 2, 1, 1, 1], "Points": points},
                                              unit_distance=d)
    xs = np.linspace(-0.2, 2.2, 1200)
    o = 1 - np.exp(-tf.evaluate(xs)[:, 3] * d)
    ref = np.array([pwf.GetValue(float(x)) for x in xs])
    assert np.abs(o - ref).max() <= OPACITY_ATOL, np.abs(o - ref).max()
    assert len(tf.extinction) <= presets.MAX_KNOTS
    # an opacity of 1 is clamped to a large finite tau
    assert np.isfinite(tf.extinction[:, 1]).all()
    assert tf.evaluate(1.5)[3] == pytest.approx(-np.log(1 - paraview.OPACITY_MAX) / d)


def test_range_rescales_the_preset_and_a_missed_range_warns():
    doc = {"Name": "C", "ColorSpace": "RGB", "RGBPoints": COOL_TO_WARM, "Points": [0, 0, 0.5, 0, 1, 0.5, 0.5, 0]}
    tf = vfray.TransferFunction.from_paraview(doc, range=(10, 30), unit_distance=1.0)
    np.testing.assert_allclose(tf.color[:, 0], [10, 20, 30])
    np.testing.assert_array_equal(tf.color[:, 1:], np.reshape(COOL_TO_WARM, (-1, 4))[:, 1:])
    assert tf.extinction[0, 0] == 10 and tf.extinction[-1, 0] == 30
    mesh = _cube(scale=100.0)   # scalars 0 to 300: [0, 1] overlaps, [-1, -0.5] does not
    vfray.TransferFunction.from_paraview(doc, mesh)
    far = dict(doc, RGBPoints=[-1, 0, 0, 0, -0.5, 1, 1, 1], Points=[-1, 0, 0.5, 0, -0.5, 1, 0.5, 0])
    with pytest.warns(UserWarning, match=r"spans \[-1, -0.5\], which misses the scalar range \[0, 300\].*--range"):
        vfray.TransferFunction.from_paraview(far, mesh)
    tf = vfray.TransferFunction.from_paraview(far, mesh, range=(0, 300))
    np.testing.assert_allclose(tf.color[:, 0], [0, 300])
    with pytest.raises(vfray.UsageError, match="LO < HI"):
        vfray.TransferFunction.from_paraview(doc, mesh, range=(1, 1))


def test_a_file_of_presets_and_picking_one_by_name(tmp_path):
    doc = [{"Name": "First", "ColorSpace": "RGB", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1]},
           {"Name": "Cool to Warm", "ColorSpace": "Diverging", "RGBPoints": COOL_TO_WARM}]
    path = _write(tmp_path, doc)
    assert vfray.TransferFunction.from_json(path, unit_distance=1.0).color.tolist() == [[0, 0, 0, 0], [1, 1, 1, 1]]
    second = vfray.TransferFunction.from_json(f"{path}#Cool to Warm", unit_distance=1.0)
    assert len(second.color) > 3 and second.color[0].tolist() == COOL_TO_WARM[:4]
    assert vfray.TransferFunction.from_paraview(path, name="cool to warm", unit_distance=1.0).color.shape == \
        second.color.shape
    with pytest.raises(vfray.TransferFunctionError) as err:
        vfray.TransferFunction.from_json(f"{path}#Rainbow", unit_distance=1.0)
    msg = str(err.value)
    assert "no ParaView preset named 'Rainbow'" in msg and "'First', 'Cool to Warm'" in msg and str(path) in msg
    # the API's tf= takes the file too, over the mesh's unit distance
    tm = _cube().prepared()
    tf = as_tf(str(path), tm)
    assert tf.extinction[-1, 1] == pytest.approx(-np.log(1 - presets.RAMP_TOP) / presets.unit_distance(tm))


@pytest.mark.parametrize("text, match", [
    ('[{"Name": "A", "RGBPoints": [0, 1, 1', "not valid JSON"),
    ('[{"Name": "A", "ColorSpace": "RGB"}]', "has no 'RGBPoints'"),
    ('[{"Name": "A", "RGBPoints": [0, 1, 1, 1, 1, 0, 0]}]', "'RGBPoints' has 7 numbers, not a multiple of 4"),
    ('[{"Name": "A", "RGBPoints": [0, 1, 1, 1], "Points": [0, 1, 0.5]}]', "'Points' has 3 numbers"),
    ('[{"Name": "A", "RGBPoints": [0, 1, 1, "x"]}]', "'RGBPoints' holds 'x'"),
    ('[{"Name": "A", "RGBPoints": [0, 1, 1, 2]}]', "colour component outside"),
    ('[{"Name": "A", "RGBPoints": [0, 1, 1, 1], "Points": [0, 1.5, 0.5, 0]}]', "opacity outside"),
    ('[{"Name": "KAAMS", "IndexedColors": [1, 1, 1, 1, 0, 0], "Annotations": ["0", "a", "1", "b"]}]',
     "categorical ParaView preset"),
    ('[{"Name": "A", "ColorSpace": "CMYK", "RGBPoints": [0, 1, 1, 1]}]', "unknown ColorSpace 'CMYK'"),
    ('[{"Name": "A", "UseLogScale": 1, "RGBPoints": [1, 1, 1, 1, 10, 0, 0, 0]}]', "log-scale"),
])
def test_errors_are_one_line_naming_the_file(tmp_path, text, match):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(vfray.TransferFunctionError, match=match) as err:
        vfray.TransferFunction.from_json(path, unit_distance=1.0)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_a_vfray_tf_json_is_used_as_it_is(tmp_path):
    data = {"color": [[0, 1, 0, 0], [1, 0, 0, 1]], "extinction": [[0, 2.0], [1, 4.0]]}
    path = _write(tmp_path, data, "tf.json")
    tf = vfray.TransferFunction.from_json(path)
    np.testing.assert_array_equal(tf.extinction, data["extinction"])   # no unit distance, no scaling
    assert as_tf(path, _cube().prepared()).extinction.tolist() == data["extinction"]
    for kwargs in ({"unit_distance": 0.5}, {"range": (0, 2)}):
        with pytest.raises(vfray.UsageError, match="for ParaView presets"):
            vfray.TransferFunction.from_json(path, **kwargs)
    with pytest.raises(vfray.UsageError, match="need a unit distance"):
        vfray.TransferFunction.from_paraview({"RGBPoints": COOL_TO_WARM})
    for doc, match in (([], "holds no presets"), ([{"RGBPoints": COOL_TO_WARM}, 3], "preset 1 is not a JSON object")):
        with pytest.raises(vfray.TransferFunctionError, match=match):
            vfray.TransferFunction.from_paraview(doc, unit_distance=1.0)


def test_the_command_line_renders_a_paraview_preset(tmp_path, capsys, device_spec):
    pts, tets = meshgen.grid_mesh(2, 2, 2)
    mesh = tmp_path / "tiny.vtu"
    meshio.write(str(mesh), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": pts[:, 0]}))
    preset = _write(tmp_path, [{"Name": "Other", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1]},
                               {"Name": "Cool to Warm", "ColorSpace": "Diverging", "RGBPoints": COOL_TO_WARM,
                                "Points": [0, 0, 0.5, 0, 1, 0.8, 0.5, 0]}])
    out = tmp_path / "out.exr"
    base = ["render", str(mesh), "-o", str(out), "--width", "8", "--height", "8", "--device", device_spec, "--quiet"]
    assert main(base + ["--tf", f"{preset}#Cool to Warm", "--unit-distance", "0.3"]) == 0
    assert out.stat().st_size > 0
    capsys.readouterr()
    # a preset that misses the data's range: one warning line suggesting --range (and --range silences it)
    far = _write(tmp_path, [{"RGBPoints": [5, 0, 0, 0, 6, 1, 1, 1]}], "far.json")
    assert main(base + ["--tf", str(far)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vfray: warning: ParaView preset") and "--range" in err[0]
    assert main(base + ["--tf", str(far), "--range", "0", "1"]) == 0
    assert capsys.readouterr().err == ""
    # a vfray TF JSON refuses --unit-distance; --tf refuses --cmap; a bad preset is a one-line error
    tfj = _write(tmp_path, {"color": [[0, 1, 1, 1]], "extinction": [[0, 1]]}, "tf.json")
    assert main(base + ["--tf", str(tfj), "--unit-distance", "0.2"]) == 2
    assert "for ParaView presets" in capsys.readouterr().err
    assert main(base + ["--tf", str(preset), "--cmap", "plasma"]) == 2
    assert "--tf is a whole transfer function" in capsys.readouterr().err
    assert main(base + ["--tf", f"{preset}#Nope"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no ParaView preset named 'Nope'" in err and "'Other', 'Cool to Warm'" in err
