"""prepare(): every validation rule with its error message, orientation, welding and the adjacency invariants."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull, Delaunay

from vfray.errors import MeshError
from vfray.mesh import FACE_VERTS, TetMesh, adjacency, from_arrays, prepare, signed_volumes6
from vfray.readers import MeshData

# Two positive tets glued on face (1,2,3), and a fifth point for tests that need one more.
PTS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], float)
TETS = np.array([[0, 1, 2, 3], [4, 1, 3, 2]])
VALS = np.arange(5, dtype=float)


def mesh(points=PTS, tets=TETS, values=VALS, source="test.vtu", **data):
    return MeshData(np.asarray(points, float), np.asarray(tets), {"s": np.asarray(values, float), **data}, source, {})


def dets(tm: TetMesh):
    return signed_volumes6(tm.points, tm.tets)


def test_two_tets():
    tm = prepare(mesh())
    c = tm.counts
    assert (c["points"], c["tets"], c["faces"], c["boundary_faces"]) == (5, 2, 7, 6)
    assert (c["inverted_fixed"], c["degenerate"], c["welded"], c["dropped_cells"]) == (0, 0, 0, 0)
    # across face 0 of tet 0 (vertices 1,2,3) lies tet 1's face opposite its vertex 4, local index 0
    assert tm.nbr[0, 0] == 1 * 4 + 0 and tm.nbr[1, 0] == 0 * 4 + 0
    assert list(tm.boundary) == [1, 2, 3, 5, 6, 7]
    assert tm.scalar_name == "s" and tm.scalar_range == (0.0, 4.0)
    np.testing.assert_array_equal(tm.bounds, [[0, 0, 0], [1, 1, 1]])
    assert tm.points.dtype == np.float32 and tm.points.shape == (5, 4) and tm.points.flags.c_contiguous
    np.testing.assert_array_equal(tm.points[:, 3], VALS)
    assert tm.tets.dtype == np.int32 and tm.nbr.dtype == np.int32 and tm.boundary.dtype == np.int32


def test_face_verts_are_outward_for_a_positive_tet():
    p = PTS[:4]
    centre = p.mean(axis=0)
    for i, f in enumerate(FACE_VERTS):
        a, b, c = p[f]
        normal = np.cross(b - a, c - a)
        assert np.dot(normal, a - centre) > 0, i  # counter-clockwise seen from outside
        assert i not in f


@pytest.mark.parametrize("bad, cell", [(5, 1), (-1, 1), (99, 0)])
def test_index_out_of_range(bad, cell):
    tets = TETS.copy()
    tets[cell, 2] = bad
    with pytest.raises(MeshError, match=rf"cell {cell} has vertex index out of range \[0, 5\).*\(test\.vtu\)"):
        prepare(mesh(tets=tets))


def test_first_bad_cell_is_named():
    tets = np.array([[0, 1, 2, 3], [0, 1, 2, 7], [0, 1, 2, -3]])
    with pytest.raises(MeshError, match=r"cell 1 .* \(2 bad cells\)"):
        prepare(mesh(tets=tets))


def test_non_integer_indices():
    with pytest.raises(MeshError, match="cell 1 has a non-integer vertex index"):
        prepare(mesh(tets=np.array([[0, 1, 2, 3], [4, 1, 3, 2.5]])))
    tm = prepare(mesh(tets=TETS.astype(float)))  # integral floats are accepted
    assert tm.counts["tets"] == 2


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf, 1e39])  # 1e39 overflows float32
def test_nonfinite_coordinates(value):
    pts = PTS.copy()
    pts[4, 1] = value
    with pytest.raises(MeshError, match=r"1 points have NaN/inf .*first: point 4, coordinates.*\(test\.vtu\)"):
        prepare(mesh(points=pts))


def test_nonfinite_scalar():
    vals = VALS.copy()
    vals[[2, 3]] = np.nan
    with pytest.raises(MeshError, match=r"2 points have NaN/inf .*first: point 2, scalar 's'"):
        prepare(mesh(values=vals))


def test_nan_policy_drop():
    pts = PTS.copy()
    pts[4] = np.nan
    tm = prepare(mesh(points=pts), nan_policy="drop")
    c = tm.counts
    assert (c["dropped_cells"], c["dropped_nan"], c["tets"], c["points"], c["unused_points"]) == (1, 1, 1, 4, 1)
    assert np.isfinite(tm.points).all() and c["boundary_faces"] == 4
    vals = VALS.copy()
    vals[0] = np.inf
    tm = prepare(mesh(values=vals), nan_policy="drop")
    assert tm.counts["dropped_nan"] == 1 and tm.scalar_range == (1.0, 4.0)
    pts[:] = np.nan
    with pytest.raises(MeshError, match="no cells left after dropping 2"):
        prepare(mesh(points=pts), nan_policy="drop")
    with pytest.raises(ValueError, match="nan_policy"):
        prepare(mesh(), nan_policy="ignore")


def test_nan_at_an_unused_point_is_harmless():
    pts = np.vstack([PTS, [np.nan, 0, 0]])
    tm = prepare(mesh(points=pts, values=np.append(VALS, np.nan)))
    assert tm.counts["unused_points"] == 1 and tm.counts["points"] == 5 and np.isfinite(tm.points).all()


def test_inverted_tets_are_reoriented():
    tets = np.array([[0, 1, 3, 2], [4, 1, 2, 3]])  # both negative
    tm = prepare(mesh(tets=tets))
    assert tm.counts["inverted_fixed"] == 2
    assert (dets(tm) > 0).all()
    # swapping local vertices 2 and 3 keeps 0 and 1 in place
    np.testing.assert_array_equal(tm.tets, [[0, 1, 2, 3], [4, 1, 3, 2]])
    assert tm.nbr[0, 0] == 4 and tm.nbr[1, 0] == 0


def test_zero_volume_tets_are_kept_and_counted():
    pts = np.vstack([PTS, [0.5, 0.5, 0]])  # point 5 lies in the plane of 0, 1, 2
    tets = np.array([[0, 1, 2, 3], [0, 1, 2, 5]])
    tm = prepare(mesh(points=pts, tets=tets, values=np.arange(6.0)))
    assert tm.counts["degenerate"] == 1 and tm.counts["tets"] == 2
    # two corners at one position (Blunt Fin's collapsed edge): degenerate whichever corners they are
    pts = np.vstack([PTS, PTS[2] * 1.0])
    for tet in ([0, 1, 2, 5], [0, 2, 1, 5], [2, 5, 0, 1], [0, 5, 2, 3]):
        tm = prepare(mesh(points=pts, tets=np.array([tet]), values=np.arange(6.0)))
        assert tm.counts["degenerate"] == 1 and (dets(tm) >= 0).all()


def test_repeated_vertex_ids_are_dropped():
    tets = np.array([[0, 1, 2, 3], [1, 2, 2, 3]])
    tm = prepare(mesh(tets=tets))
    assert tm.counts["dropped_collapsed"] == 1 and tm.counts["dropped_cells"] == 1 and tm.counts["tets"] == 1


def test_weld():
    # the second tet has its own copies of points 1, 2, 3 (a few ulps away)
    pts = np.vstack([PTS, PTS[1:4] + 1e-9])
    tets = np.array([[0, 1, 2, 3], [4, 5, 7, 6]])
    vals = np.arange(8.0)
    apart = prepare(mesh(points=pts, tets=tets, values=vals))
    assert apart.counts["boundary_faces"] == 8 and apart.counts["welded"] == 0
    tm = prepare(mesh(points=pts, tets=tets, values=vals), weld=1e-6)
    c = tm.counts
    assert (c["welded"], c["points"], c["faces"], c["boundary_faces"], c["unused_points"]) == (3, 5, 7, 6, 3)
    assert tm.nbr[0, 0] >= 0 and (dets(tm) > 0).all()
    # a tet whose two points merge collapses and is dropped
    pts = np.vstack([PTS, PTS[3] + [0, 0, 1e-9]])
    tm = prepare(mesh(points=pts, tets=np.array([[0, 1, 2, 3], [1, 2, 3, 5], [4, 1, 3, 2]]), values=np.arange(6.0)),
                 weld=1e-6)
    assert tm.counts["welded"] == 1 and tm.counts["dropped_collapsed"] == 1 and tm.counts["tets"] == 2
    assert tm.counts["faces"] == 7


def test_duplicate_cells():
    with pytest.raises(MeshError, match=r"cells 0 and 1 have the same four vertices \(2 duplicated cells\).*test\.vtu"):
        # an isolated pair: no face is shared three times, every face looks interior
        prepare(mesh(tets=np.array([[0, 1, 2, 3], [3, 2, 1, 0]])))
    # a weld that makes a cell coincide with another is caught too (here: a face in three cells)
    pts = np.vstack([PTS, PTS[4] + 1e-9])
    tets = np.array([[0, 1, 2, 3], [4, 1, 3, 2], [5, 1, 3, 2]])
    with pytest.raises(MeshError, match="non-manifold"):
        prepare(mesh(points=pts, tets=tets, values=np.arange(6.0)), weld=1e-6)


def test_non_manifold_face():
    pts = np.vstack([PTS, [1, 1, -1]])
    tets = np.array([[0, 1, 2, 3], [4, 1, 3, 2], [5, 1, 2, 3]])
    with pytest.raises(MeshError,
                       match=r"non-manifold.*face \(1, 2, 3\) is shared by 3 tets \[0, 1, 2\].*\(test\.vtu\)"):
        prepare(mesh(points=pts, tets=tets, values=np.arange(6.0)))


def test_empty_meshes():
    with pytest.raises(MeshError, match=r"empty mesh: no cells \(5 points\).*test\.vtu"):
        prepare(mesh(tets=np.zeros((0, 4), int)))
    with pytest.raises(MeshError, match="has 2 cells but no points"):
        prepare(mesh(points=np.zeros((0, 3)), values=np.zeros(0)))


def test_scalar_choice():
    m = mesh(Density=VALS * 2, speed=VALS)
    assert prepare(m).scalar_name == "Density"  # density is the default, whatever its case
    assert prepare(m, "speed").scalar_name == "speed"
    assert prepare(m, "SPEED").scalar_name == "speed"
    assert prepare(mesh(), None).scalar_name == "s"  # no density: the first array
    with pytest.raises(MeshError, match=r"unknown scalar 'pressure'; available: s, Density, speed \(test\.vtu\)"):
        prepare(m, "pressure")
    with pytest.raises(MeshError, match="no point data"):
        prepare(MeshData(PTS, TETS, {}, "grid.bin", {}))


def test_shapes_are_checked():
    with pytest.raises(MeshError, match=r"tets have shape \(2, 3\)"):
        prepare(mesh(tets=TETS[:, :3]))
    with pytest.raises(MeshError, match=r"points have shape \(5, 2\)"):
        prepare(mesh(points=PTS[:, :2]))
    with pytest.raises(MeshError, match=r"scalar 's' has shape \(4,\), expected \(5,\)"):
        prepare(mesh(values=VALS[:4]))


def test_from_arrays():
    tm = from_arrays(PTS, TETS, VALS, name="T")
    assert tm.scalar_name == "T" and tm.source == "<arrays>" and tm.counts["faces"] == 7
    tm = from_arrays(PTS, TETS[:, [0, 1, 3, 2]], VALS, weld=0.0)
    assert tm.counts["inverted_fixed"] == 2 and tm.counts["welded"] == 0


def test_packed_and_lexsort_adjacency_agree():
    # ids >= 2**21 cannot be packed into one int64 key; the lexsort path must give the same pairs
    rng = np.random.default_rng(0)
    tets = Delaunay(rng.random((60, 3))).simplices
    nbr_small, nf_small = adjacency(tets, 60)
    big = tets + 2**22
    nbr_big, nf_big = adjacency(big, 2**23)
    assert nf_small == nf_big and np.array_equal(nbr_small, nbr_big)
    with pytest.raises(MeshError, match=r"face \(4194304, 4194305, 4194306\) is shared by 3"):
        adjacency(np.array([[0, 1, 2, 3], [0, 1, 2, 4], [0, 1, 2, 5]]) + 2**22, 2**23)


@pytest.mark.parametrize("seed", range(5))
def test_random_delaunay_meshes(seed):
    """Random tetrahedralisations, vertex order shuffled in every tet: orientation, symmetry, hull faces, volume."""
    rng = np.random.default_rng(seed)
    pts = rng.random((200 + 100 * seed, 3))
    tets = Delaunay(pts).simplices
    tets = np.take_along_axis(tets, np.argsort(rng.random(tets.shape), axis=1), axis=1)
    tm = from_arrays(pts, tets, pts[:, 0])
    assert (dets(tm) >= 0).all() and tm.counts["inverted_fixed"] > 0
    flat = tm.nbr.ravel()
    inner = np.flatnonzero(flat >= 0)
    assert (flat[flat[inner]] == inner).all()
    hull = ConvexHull(pts)
    assert tm.counts["boundary_faces"] == len(hull.simplices)
    assert tm.counts["faces"] == (4 * len(tets) + len(hull.simplices)) // 2
    assert dets(tm).sum() / 6 == pytest.approx(hull.volume, rel=1e-5)
    # each boundary half-face faces outward: the hull's centre lies behind it
    faces = tm.points[:, :3][tm.tets[tm.boundary // 4][np.arange(len(tm.boundary))[:, None],
                                                       FACE_VERTS[tm.boundary % 4]]]
    normal = np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0])
    assert (np.einsum("ij,ij->i", normal, faces[:, 0] - pts.mean(axis=0)) > 0).all()


def test_input_mesh_is_not_modified():
    m = mesh(tets=np.array([[0, 1, 3, 2], [4, 1, 2, 3]]))
    before = m.tets.copy()
    prepare(m)
    np.testing.assert_array_equal(m.tets, before)
