"""Cell data (the users-API issue): a scalar per cell renders exactly as piecewise constant per cell, against the
float64 reference integrating each tet's constant value; `--cell-to-point` averages it to the points first;
files' cell arrays reach the tets they were split into."""

import json

import meshio
import numpy as np
import pytest

import meshgen
import vfray
from helpers import TOL, configs, hex_block, reference_image
from vfray.cli import main

TF = {"color": [[0.0, 0.2, 0.4, 1.0], [0.5, 0.9, 0.2, 0.3], [1.0, 1.0, 0.6, 0.1]],
      "extinction": [[0.0, 0.8], [0.5, 3.0], [1.0, 2.5]]}


def _cams():
    kw = dict(eye=(0.7, 0.2, 3.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=14, height=11)
    return [vfray.Camera(**kw, ortho=0.8), vfray.Camera(**kw, fov=30)]


@pytest.fixture(scope="module")
def cell_mesh():
    pts, tets = meshgen.grid_mesh(3, 2, 2)
    values = np.random.default_rng(7).uniform(0.0, 1.0, len(tets))
    return pts, tets, values


# Two configurations (each scheduler's kernel family builds a program for cell data, ~3 s cold each) by
# default, every one behind --runslow.
QUICK = [("tile", "none"), ("ray", "hash")]


@pytest.mark.parametrize("name,cache", QUICK)
def test_cell_data_is_piecewise_constant(cell_mesh, dev, name, cache):
    """Orthographic and perspective: within TOL of the reference, which takes each tet's own value over its
    whole chord (a jump at every face); 0 lost rays."""
    check_cell_data(cell_mesh, dev, name, cache)


@pytest.mark.slow
@pytest.mark.parametrize("name,cache", [c for c in configs() if c not in QUICK])
def test_cell_data_every_scheduler(cell_mesh, dev, name, cache):
    check_cell_data(cell_mesh, dev, name, cache)


def check_cell_data(cell_mesh, dev, name, cache):
    pts, tets, values = cell_mesh
    mesh = vfray.Mesh.from_arrays(pts, tets, cell_scalar=values)
    assert mesh.scalar is None and np.array_equal(mesh.cell_scalar, values)
    tm = mesh.prepared()
    assert tm.cell_scalar is not None and tm.scalar_range == (values.min(), values.max())
    for cam in _cams():
        ref = reference_image(tm, cam, TF, tm.cell_scalar)
        img = vfray.render(mesh, cam, TF, device=dev, scheduler=name, face_cache=cache)
        assert img.stats["lost_rays"] == 0
        err = float(np.abs(img.rgba - ref).max())
        assert err <= TOL, f"{name}/{cache} {'ortho' if cam.ortho else 'perspective'}: {err:.3g}"
        # not the image of the linear field through the same values averaged to the points
        smooth = reference_image(tm, cam, TF, vfray.Mesh.from_arrays(pts, tets, cell_scalar=values,
                                                            cell_to_point=True).scalar)
        assert float(np.abs(smooth - ref).max()) > 50 * TOL


def test_cell_to_point_averages_the_cells(cell_mesh, dev):
    """cell_to_point: each point the mean of the values of the cells that use it, then the point-data path."""
    pts, tets, values = cell_mesh
    mesh = vfray.Mesh.from_arrays(pts, tets, cell_scalar=values, cell_to_point=True)
    expect = np.array([values[(tets == k).any(axis=1)].mean() for k in range(len(pts))])
    np.testing.assert_allclose(mesh.scalar, expect, rtol=1e-12)
    tm = mesh.prepared()
    assert tm.cell_scalar is None
    cam = _cams()[0]
    img = vfray.render(mesh, cam, TF, device=dev)
    assert float(np.abs(img.rgba - reference_image(tm, cam, TF, expect[tm.point_ids])).max()) <= TOL


def test_a_file_s_cell_arrays_reach_their_tets(tmp_path, dev):
    """Hexahedra with a cell array (and a vector one, as its magnitude) in .vtu and legacy .vtk: every tet
    carries the value of the hexahedron whose corners it is made of, the image matches the reference, and
    --cell-to-point averages over the hexahedra (each once, whatever its split)."""
    pts, hexes = hex_block(3, 2, 2, seed=3)
    cv = np.random.default_rng(2).uniform(0.0, 1.0, len(hexes))
    vec = np.stack([cv, 2 * cv, 2 * cv], axis=1)
    for ext in ("vtu", "vtk"):
        path = tmp_path / f"hexes.{ext}"
        meshio.write(str(path), meshio.Mesh(pts, [("hexahedron", hexes)], cell_data={"p": [cv], "v": [vec]}))
        mesh = vfray.load(path)
        raw = mesh.raw
        assert mesh.scalar_name == "p" and sorted(raw.cell_data) == ["p", "v_magnitude"]
        owner = raw.tet_cell
        for t, h in zip(raw.tets, owner):   # each tet is made of its hexahedron's corners
            assert set(t) <= set(hexes[h])
        np.testing.assert_array_equal(raw.cell_data["p"], cv[owner])
        np.testing.assert_allclose(raw.cell_data["v_magnitude"], 3 * cv[owner])
        tm = mesh.prepared()
        cam = vfray.Camera(eye=(3.5, 2.2, 6.0), center=(1.5, 1.0, 1.0), up=(0, 1, 0), width=12, height=10, ortho=2.0)
        img = vfray.render(mesh, cam, TF, device=dev)
        assert float(np.abs(img.rgba - reference_image(tm, cam, TF, tm.cell_scalar)).max()) <= TOL
        avg = vfray.load(path, cell_to_point=True).scalar
        expect = np.array([cv[(hexes == k).any(axis=1)].mean() for k in range(len(pts))])
        np.testing.assert_allclose(avg, expect, rtol=1e-12)


def test_cell_data_errors_and_the_command_line(tmp_path, capsys, device_spec):
    """A NaN cell value: one line naming the tet (or dropped with --nan-policy drop); --scalar picks a cell
    array by name, --cell-to-point switches to points, and --stats says which."""
    pts, tets = meshgen.grid_mesh(2, 2, 1)
    values = np.linspace(0.0, 1.0, len(tets))
    bad = values.copy()
    bad[3] = np.nan
    with pytest.raises(vfray.MeshError, match="1 cells have a NaN/inf value of 'scalar' \\(first: tet 3") as e:
        vfray.Mesh.from_arrays(pts, tets, cell_scalar=bad).prepared()
    assert "\n" not in str(e.value)
    tm = vfray.Mesh.from_arrays(pts, tets, cell_scalar=bad, nan_policy="drop").prepared()
    assert tm.counts["dropped_nan"] == 1 and len(tm.tets) == len(tets) - 1
    with pytest.raises(vfray.UsageError, match="not both"):
        vfray.Mesh.from_arrays(pts, tets, np.zeros(len(pts)), cell_scalar=values)
    path = tmp_path / "cells.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": pts[:, 0]},
                                        cell_data={"pressure": [values]}))
    mesh_bytes = []
    for extra in (["--scalar", "pressure"], ["--scalar", "pressure", "--cell-to-point"], []):
        st = tmp_path / "s.json"
        code = main(["render", str(path), "-o", str(tmp_path / "o.exr"), "--stats", str(st), "--width", "8",
                     "--height", "8", "--device", device_spec, "--quiet", *extra])
        assert code == 0, capsys.readouterr().err
        stats = json.loads(st.read_text())
        assert stats["scalar"] == ("pressure" if extra else "f") and stats["lost_rays"] == 0
        mesh_bytes.append(stats["device_mesh_bytes"])
    # cell data takes one float per tet on the device; averaged to the points, nothing more than point data
    assert mesh_bytes[0] - mesh_bytes[2] == 4 * len(tets) and mesh_bytes[1] == mesh_bytes[2]


def test_a_constant_cell_array_is_said():
    """A cell array constant over the cells renders uniform: one warning, from the library as a Python warning."""
    pts, tets = meshgen.grid_mesh(1, 1, 1)
    mesh = vfray.Mesh.from_arrays(pts, tets, cell_scalar=np.full(len(tets), 0.25))
    with pytest.warns(UserWarning, match="cell array 'scalar' is constant \\(0.25\\) over the cells"):
        mesh.prepared()
