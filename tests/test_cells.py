"""Conforming splits into tets: the 5-tet structured grid, every vertex numbering of hex/wedge/pyramid,
then through files."""

import itertools

import meshio
import numpy as np
import pytest

from helpers import HEX_CORNERS, hex_block
from vfray.mesh import FACE_VERTS, adjacency, from_arrays, load_tet_mesh, prepare
from vfray.readers import load, split_hexahedra, split_pyramids, split_structured, split_wedges


def sorted_faces(tets):
    return np.sort(tets[:, FACE_VERTS].reshape(-1, 3).astype(np.int64), axis=1)


# ---------------------------------------------------------------------------------------------
# the 5-tet structured split


def test_structured_split_conforms_on_odd_and_even_grids():
    for dims in [(2, 2, 2), (3, 4, 5), (5, 3, 2)]:
        n = dims[0] * dims[1] * dims[2]
        i, j, k = np.unravel_index(np.arange(n), dims[::-1])[::-1]
        pts = np.stack([i, j, k], axis=1).astype(float)
        tets = split_structured(dims)
        tm = from_arrays(pts, tets, np.zeros(n))
        cells = (dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1)
        quads = 2 * sum((dims[a] - 1) * (dims[b] - 1) for a, b in ((0, 1), (1, 2), (0, 2)))
        assert tm.counts["tets"] == 5 * cells and tm.counts["boundary_faces"] == 2 * quads
        assert tm.counts["degenerate"] == 0
        assert signed_volume(tm).sum() == pytest.approx(cells)


def signed_volume(tm):
    p = tm.points[:, :3].astype(np.float64)
    a, b, c, d = (p[tm.tets[:, i]] for i in range(4))
    return np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) / 6


# ---------------------------------------------------------------------------------------------
# hexahedron / wedge / pyramid splits: exhaustive over vertex numberings, then through files

CUBE = HEX_CORNERS.astype(float)  # the unit hexahedron, VTK vertex order
HEX_QUADS = [(0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
WEDGE = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1]], float)
WEDGE_QUADS = [(0, 1, 4, 3), (1, 2, 5, 4), (2, 0, 3, 5)]
WEDGE_TRIS = [(0, 1, 2), (3, 4, 5)]
PYRAMID = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1]])


def rule_triangles(cells, quads, tris=()):
    """The triangles each cell's faces must split into: quads cut through their lowest global id."""
    out = []
    for q in quads:
        a, b, c, d = (cells[:, i] for i in q)
        first = np.minimum(a, c) < np.minimum(b, d)
        out.append(np.where(first[:, None], np.stack([a, b, c], 1), np.stack([b, c, d], 1)))
        out.append(np.where(first[:, None], np.stack([a, c, d], 1), np.stack([b, d, a], 1)))
    out += [cells[:, list(t)] for t in tris]
    return np.sort(np.concatenate(out), axis=1)


@pytest.mark.parametrize(
    "shape, splitter, quads, tris, per_cell",
    [
        (CUBE, split_hexahedra, HEX_QUADS, (), (5, 6)),
        (WEDGE, split_wedges, WEDGE_QUADS, WEDGE_TRIS, (3,)),
        (PYRAMID, split_pyramids, [(0, 1, 2, 3)], [(0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)], (2,)),
    ],
    ids=["hexahedron", "wedge", "pyramid"],
)
def test_split_every_vertex_numbering(shape, splitter, quads, tris, per_cell):
    """For every ranking of a cell's ids: the tets tile the cell and its faces follow the lowest-id rule."""
    k = len(shape)
    perms = np.array(list(itertools.permutations(range(k))))  # 8! = 40,320 hexes
    ncell = len(perms)
    # cell c's local vertex i gets global id c*k + perms[c, i], at position shape[i] + (2c, 0, 0)
    cells = np.arange(ncell)[:, None] * k + perms
    pts = np.zeros((ncell * k, 3))
    pts[cells.ravel()] = np.tile(shape, (ncell, 1)) + np.repeat(np.arange(ncell) * 2.0, k)[:, None] * [1, 0, 0]
    tets = splitter(cells)
    assert set(np.bincount(tets.min(axis=1) // k, minlength=ncell)) <= set(per_cell)
    tm = from_arrays(pts, tets, np.zeros(len(pts)))
    assert tm.counts["degenerate"] == 0
    vol = signed_volume(tm)
    cell_volume = {8: 1.0, 6: 0.5, 5: 1 / 3}[k]
    np.testing.assert_allclose(np.bincount(tm.tets.min(axis=1) // k, vol), cell_volume, rtol=1e-6)
    boundary = np.unique(sorted_faces(tm.tets)[tm.boundary], axis=0)
    assert np.array_equal(boundary, np.unique(rule_triangles(cells, quads, tris), axis=0))


def boundary_quads(nx, ny, nz):
    return 2 * (nx * ny + ny * nz + nx * nz)


@pytest.mark.parametrize("seed", [None, 1, 2])
def test_hex_vtu_split_conforms(tmp_path, seed):
    nx, ny, nz = 3, 2, 2
    pts, hexes = hex_block(nx, ny, nz, seed)
    path = tmp_path / "block.vtu"
    meshio.write_points_cells(path, pts, [("hexahedron", hexes)], point_data={"T": pts[:, 0], "U": pts})
    raw = load(path)
    assert raw.info["split"] == {"hexahedron": 12} and set(raw.point_data) == {"T", "U_magnitude"}
    tm = prepare(raw)  # a face in > 2 tets would raise
    assert tm.scalar_name == "T"
    assert tm.counts["boundary_faces"] == 2 * boundary_quads(nx, ny, nz)  # nothing unpaired inside
    assert signed_volume(tm).sum() == pytest.approx(nx * ny * nz)


def five_tet_split(hexes, central):
    """A test-local split that ignores the lowest-id rule: the 5-tet split around tet 0-2-5-7 or 1-3-4-6."""
    if central == "0257":
        local = [[0, 2, 5, 7], [1, 0, 2, 5], [3, 0, 2, 7], [4, 0, 5, 7], [6, 2, 5, 7]]
    else:
        local = [[1, 3, 4, 6], [0, 1, 3, 4], [2, 1, 3, 6], [5, 1, 4, 6], [7, 3, 4, 6]]
    return hexes[:, local].reshape(-1, 4)


def test_non_conforming_split_is_caught_by_adjacency():
    pts, hexes = hex_block(2, 2, 2)
    good = split_hexahedra(hexes)
    nbr, _ = adjacency(good, len(pts))
    assert (nbr < 0).sum() == 2 * boundary_quads(2, 2, 2)
    # Hex 0 (the corner cell) with sequential ids has diagonals 1-6, 3-6, 4-6 on its three interior
    # faces; the 0-2-5-7 split cuts them 2-5, 2-7, 5-7 instead: 3 quads x 4 unpaired triangles.
    bad = np.concatenate([five_tet_split(hexes[:1], "0257"), split_hexahedra(hexes[1:])])
    nbr_bad, _ = adjacency(bad, len(pts))
    assert (nbr_bad < 0).sum() == 2 * boundary_quads(2, 2, 2) + 12
    tm = from_arrays(pts, bad, np.zeros(len(pts)))
    assert tm.counts["boundary_faces"] == 2 * boundary_quads(2, 2, 2) + 12


def test_wedge_and_pyramid_meshes(tmp_path):
    nx, ny, nz = 2, 2, 2
    pts, hexes = hex_block(nx, ny, nz, seed=5)
    # wedges: every hex cut by its plane 0-2-6-4 (the same plane family everywhere, so conforming)
    wedges = np.concatenate([hexes[:, [0, 1, 2, 4, 5, 6]], hexes[:, [0, 2, 3, 4, 6, 7]]])
    path = tmp_path / "wedges.vtu"
    meshio.write_points_cells(path, pts, [("wedge", wedges)], point_data={"s": pts[:, 2]})
    tm = load_tet_mesh(path)
    assert tm.counts["split"] == {"wedge": 16} and tm.counts["tets"] == 48
    assert tm.counts["boundary_faces"] == 2 * boundary_quads(nx, ny, nz)
    assert signed_volume(tm).sum() == pytest.approx(8)
    # pyramids: each hex's six faces to a centre point
    centres = len(pts) + np.arange(len(hexes))
    pts2 = np.vstack([pts, pts[hexes].mean(axis=1)])
    pyr = np.concatenate([np.column_stack([hexes[:, list(q)], centres]) for q in HEX_QUADS])
    path = tmp_path / "pyramids.vtu"
    meshio.write_points_cells(path, pts2, [("pyramid", pyr)], point_data={"s": pts2[:, 2]})
    tm = load_tet_mesh(path)
    assert tm.counts["split"] == {"pyramid": 48} and tm.counts["tets"] == 96
    assert tm.counts["boundary_faces"] == 2 * boundary_quads(nx, ny, nz)
    assert signed_volume(tm).sum() == pytest.approx(8)


def test_mixed_row_of_cells(tmp_path):
    """hex | 6 pyramids | 2 wedges | hex, glued by quads: every shared quad gets one diagonal."""
    pts, hexes = hex_block(4, 1, 1, seed=3)
    h0, h1, h2, h3 = hexes
    centre = len(pts)
    pts = np.vstack([pts, pts[h1].mean(axis=0)])
    cells = [
        ("hexahedron", np.array([h0, h3])),
        ("pyramid", np.array([np.append(h1[list(q)], centre) for q in HEX_QUADS])),
        ("wedge", np.array([h2[[0, 1, 5, 3, 2, 6]], h2[[0, 5, 4, 3, 6, 7]]])),  # cut by plane 0-5-6-3
        ("triangle", np.array([[0, 1, 2]])),  # surface cells are ignored next to volume cells
    ]
    path = tmp_path / "mixed.vtu"
    meshio.write_points_cells(path, pts, cells, point_data={"s": np.arange(len(pts), dtype=float)})
    tm = load_tet_mesh(path)
    assert tm.counts["split"] == {"hexahedron": 2, "pyramid": 6, "wedge": 2}
    assert tm.counts["ignored"] == {"triangle": 1}
    assert tm.counts["boundary_faces"] == 2 * boundary_quads(4, 1, 1)
    assert signed_volume(tm).sum() == pytest.approx(4)
