"""vfray.datasets: the registry's names, errors, the synthetic cube-1m
and the fixed views (as compare.py computed them)."""

import numpy as np
import pytest

import vfray
from vfray import datasets
from vfray import tf as tfmod
from vfray.errors import InputError, UsageError

# Each paper dataset's bounds and its view at 512² as host/compare.py's camera_for computed them (same floats).
VIEWS_512 = {
    "blunt_fin": ([[-7.815747261047363, 0.0, 0.0], [14.362203598022461, 8.327558517456055, 5.7242512702941895]],
                  [3.273228168487549, 4.163779258728027, 51.60540364450693], [0.0, 1.0, 0.0], 11.088975429534912),
    "lox_post": ([[-14.986842155456543, -14.996709823608398, 0.0], [15.0, 14.996709823608398, 4.820525169372559]],
                 [0.006578922271728516, 73.93349333553431, 45.095764961957016], [0.0, 0.0, 1.0], 14.996709823608398),
    "combustor": ([[0.0, -5.662140846252441, 23.33116912841797],
                   [16.510000228881836, 5.662140846252441, 36.19499969482422]],
                  [35.7334183185537, 27.47841820411278, 57.24150261573388], [0.0, 1.0, 0.0], 10.831407279871344),
    "slac_pillbox": ([[-0.00871338415890932, 0.0, -0.675000011920929], [0.00871338415890932, 0.0999998152256012,
                      0.675000011920929]], [0.0, 0.0499999076128006, 2.7076216276815153], [0.0, 1.0, 0.0],
                     0.05099990576505661),
}


def test_names():
    assert datasets.names() == ["blunt_fin", "lox_post", "combustor", "slac_pillbox", "cube-1m"]
    assert datasets.PAPER == ("blunt_fin", "lox_post", "combustor", "slac_pillbox")
    assert all(datasets.get(n).key == n for n in datasets.names())


def test_unknown_name_lists_the_valid_ones():
    with pytest.raises(UsageError, match=r"unknown dataset bluntfin \(valid: blunt_fin, lox_post, .*cube-1m\)"):
        datasets.get("bluntfin")
    with pytest.raises(UsageError, match="unknown dataset"):
        datasets.camera("nosuch", [[0, 0, 0], [1, 1, 1]], 16)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(InputError, match=r"file not found: .*Pillbox3TenDSlice\.ncdf"):
        datasets.paths("slac_pillbox", tmp_path)
    assert datasets.paths("cube-1m", tmp_path) == {"mesh": None, "q": None, "mode": None}


@pytest.mark.parametrize("name", sorted(VIEWS_512))
def test_paper_views_are_compares(name):
    bounds, eye, up, half = VIEWS_512[name]
    cam = datasets.camera(name, np.array(bounds), 512)
    assert cam.describe() == {"eye": eye, "center": (0.5 * (np.array(bounds[0]) + bounds[1])).tolist(), "up": up,
                              "width": 512, "height": 512, "ortho": half, "fov": None}


def test_cube_view():
    cam = datasets.camera("cube-1m", np.array([[0.0, 0, 0], [1, 1, 1]]))
    assert cam.describe() == {"eye": [1.197, 1.430, 2.824], "center": [0.5, 0.5, 0.5], "up": [0.0, 0.0, 1.0],
                              "width": 1024, "height": 1024, "ortho": 0.883, "fov": None}


def test_cube_1m():
    mesh = datasets.load_prepared("cube-1m")
    assert mesh.counts["tets"] == 55**3 * 6 == 998_250 and mesh.counts["points"] == 56**3
    assert mesh.counts["boundary_faces"] == 6 * 2 * 55**2
    np.testing.assert_array_equal(mesh.bounds, [[0, 0, 0], [1, 1, 1]])
    p = mesh.points.astype(np.float64)
    assert mesh.scalar_name == "x+y+z" and mesh.scalar_range == (0.0, 3.0)
    np.testing.assert_allclose(p[:, 3], p[:, 0] + p[:, 1] + p[:, 2], atol=1e-6)
    assert mesh.counts.get("inverted_fixed", 0) == 0


def test_load_and_default_tf(data_dir):
    public = datasets.load("blunt_fin", data_dir)
    assert isinstance(public, vfray.Mesh) and public.scalar_name == "density" and public.points.dtype == np.float64
    mesh = datasets.load_prepared("blunt_fin", data_dir)
    assert mesh.counts["tets"] == 187_395 and mesh.scalar_name == "density"
    a = tfmod.default_for(mesh)   # viridis and an opacity ramp from 0 (tests/test_presets.py: its top)
    np.testing.assert_array_equal(a.color, vfray.TransferFunction.preset("viridis", mesh).color)
    assert a.extinction[:, 0].tolist() == list(mesh.scalar_range) and a.extinction[0, 1] == 0 < a.extinction[1, 1]
