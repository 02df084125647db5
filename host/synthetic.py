"""Synthetic tetrahedral meshes: conforming Kuhn (6 tets per cube) splits of box grids, as NumPy arrays."""

from __future__ import annotations

import itertools

import numpy as np

# Kuhn (Freudenthal) split of the unit cube: one tet per axis permutation, each a monotone path
# 000 -> e_p0 -> e_p0+e_p1 -> 111 along the main diagonal. Every cube is split the same way
# (translation-invariant), which is what makes neighbouring cubes' faces match (conforming).
_KUHN = np.array([[0, (1 << p[0]), (1 << p[0]) | (1 << p[1]), 7] for p in itertools.permutations(range(3))],
                 dtype=np.int64)  # corner ids: bit 0 = +x, bit 1 = +y, bit 2 = +z
# The path's tet has det[e_p0, e_p1, e_p2] = the permutation's sign: odd ones get vertices 2 and 3 swapped.
_ODD = np.array([sum(p[i] > p[j] for i in range(3) for j in range(i + 1, 3)) % 2
                 for p in itertools.permutations(range(3))], dtype=bool)


def _compact(points, tets):
    """Drop unused vertices and renumber (in place on TETS), so sub-meshes carry only their own points: each
    kept vertex's new id is its rank among the kept (np.unique's numbering, without its sort); a whole
    grid uses every vertex and is returned as it is."""
    used = np.zeros(len(points), bool)
    used[tets.ravel()] = True
    if used.all():
        return points, tets
    rank = np.cumsum(used) - 1
    for r0 in range(0, len(tets), 1 << 20):
        tets[r0:r0 + (1 << 20)] = rank[tets[r0:r0 + (1 << 20)]]
    return np.ascontiguousarray(points[used]), tets


def grid_cells_mesh(keep, lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0)):
    """Kuhn-split the cubes of an (nx, ny, nz) grid over [lo, hi] where the boolean array keep is true.

    Removing cubes from a conforming grid leaves it conforming, so this builds the non-convex
    test meshes. Vertices are exactly np.linspace grid points; tets are positively oriented.
    """
    keep = np.asarray(keep, dtype=bool)
    nx, ny, nz = keep.shape
    axes = [np.linspace(start, stop, n + 1) for start, stop, n in zip(lo, hi, (nx, ny, nz))]
    gx, gy, gz = np.meshgrid(*axes, indexing="ij")
    points = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)

    def vid(i, j, k):
        return (i * (ny + 1) + j) * (nz + 1) + k

    ci, cj, ck = np.nonzero(keep)
    bits = np.arange(8)
    # a cube's corner, by its bit pattern, is its first corner's vertex id plus a fixed offset
    offset = vid(bits & 1, (bits >> 1) & 1, (bits >> 2) & 1)
    # positive orientation: the grid maps the unit cube by a diagonal scaling, whose sign flips the table's
    odd = _ODD ^ bool(np.prod(np.sign(np.subtract(hi, lo, dtype=np.float64))) < 0)
    kuhn = _KUHN.copy()
    kuhn[odd, 2], kuhn[odd, 3] = _KUHN[odd, 3], _KUHN[odd, 2]
    tets = vid(ci, cj, ck)[:, None, None] + offset[kuhn][None]   # (cells, 6, 4): no (cells, 8) arrays
    return _compact(points, tets.reshape(-1, 4))


def grid_mesh(nx, ny, nz, lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0)):
    """Conforming 6-tets-per-cube (Kuhn) tetrahedralisation of an nx*ny*nz box grid."""
    return grid_cells_mesh(np.ones((nx, ny, nz), dtype=bool), lo, hi)
