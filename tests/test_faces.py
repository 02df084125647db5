"""Face matching (vfray.faces): the hash only proposes, the vertex ids decide; collisions change nothing."""

import numpy as np
import pytest

import meshgen
from vfray import faces
from vfray.errors import MeshError


def _mesh(seed=0):
    """A Kuhn grid with a hole, its points and tets shuffled (faces of one vertex spread over the tets)."""
    keep = np.random.default_rng(seed).random((5, 4, 3)) < 0.8
    pts, tets = meshgen.grid_cells_mesh(keep)
    rng = np.random.default_rng(seed + 1)
    perm = rng.permutation(len(pts))
    return np.argsort(perm)[tets][rng.permutation(len(tets))].astype(np.int32), len(pts)


@pytest.mark.parametrize("offset", [0, 2**22])   # ids below 2^21 (exact keys) and beyond (signatures)
def test_collisions_change_nothing(monkeypatch, offset):
    tets, n = _mesh()
    tets = tets + offset
    nbr, nfaces = faces.adjacency(tets, n + offset)
    # every interior face paired with the one half-face of the same three vertices, the rest boundary
    ids = faces.sorted_triples(tets, np.arange(4 * len(tets)))
    inner = nbr.ravel() >= 0
    assert np.array_equal(ids[inner], ids[nbr.ravel()[inner]])
    assert nfaces == len(np.unique(ids, axis=0)) and (nbr.ravel()[nbr.ravel()[inner]] == np.flatnonzero(inner)).all()
    # a hash that says nothing (every face of a vertex alike): proposed pairs fail the check or groups grow
    # past two, and the exact matching finds the same neighbours
    monkeypatch.setattr(faces, "_MIX", (np.uint64(0),) * 3)
    again, nfaces_again = faces.adjacency(tets, n + offset)
    assert np.array_equal(again, nbr) and nfaces_again == nfaces


def test_errors_name_the_file_s_numbering():
    """Under a renumbering (TET_NAMES, POINT_NAMES), messages name the first bad face or cell as the file does."""
    tets = np.array([[0, 1, 2, 3], [0, 1, 2, 4], [0, 1, 2, 5], [6, 7, 8, 9], [6, 7, 8, 10], [6, 7, 8, 11]])
    point_names = np.array([20, 21, 22, 23, 24, 25, 0, 1, 2, 3, 4, 5])
    with pytest.raises(MeshError, match=r"face \(0, 1, 2\) is shared by 3 tets \[7, 8, 9\] \(2 such faces\)"):
        faces.adjacency(tets, 12, tet_names=np.array([1, 2, 3, 7, 8, 9]), point_names=point_names)
    twice = np.array([[0, 1, 2, 3], [4, 5, 6, 7], [3, 2, 1, 0], [7, 6, 5, 4]])
    with pytest.raises(MeshError, match=r"cells 0 and 5 have the same four vertices \(4 duplicated cells\)"):
        faces.adjacency(twice, 8, tet_names=np.array([7, 0, 9, 5]))
