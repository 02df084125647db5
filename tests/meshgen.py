"""Tetrahedral meshes and transfer functions for the tests (NumPy/SciPy; the Kuhn grids are vfray.synthetic's)."""

import itertools

import numpy as np
import scipy.spatial

from vfray.synthetic import grid_cells_mesh, grid_mesh  # noqa: F401  (the tests' grids)


def signed_volumes(points, tets):
    """Six times the signed volume of each tet: det[v1-v0, v2-v0, v3-v0]."""
    p = np.asarray(points, dtype=np.float64)[np.asarray(tets)]
    return np.linalg.det(p[:, 1:] - p[:, :1])


def orient_positive(points, tets):
    """A copy of tets with vertices 2 and 3 swapped wherever the signed volume is negative."""
    tets = np.array(tets, dtype=np.int64, copy=True)
    neg = signed_volumes(points, tets) < 0
    tets[neg, 2], tets[neg, 3] = tets[neg, 3].copy(), tets[neg, 2].copy()
    return tets


def block_with_hole(n=3, nz=2, lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0)):
    """An n*n*nz grid block with the middle third of cells in x and y removed: a through-hole along z.

    n must be a multiple of 3; with n = 3 the hole is cell column (1, 1).
    """
    if n % 3:
        raise ValueError("block_with_hole: n must be a multiple of 3")
    i, j, _ = np.indices((n, n, nz))
    m = n // 3
    hole = (i >= m) & (i < 2 * m) & (j >= m) & (j < 2 * m)
    return grid_cells_mesh(~hole, lo, hi)


def u_shape_cells(n=3, nz=1):
    """The kept-cell mask of u_shape: columns i of the middle third are removed for rows j >= n/3."""
    if n % 3:
        raise ValueError("u_shape: n must be a multiple of 3")
    i, j, _ = np.indices((n, n, nz))
    m = n // 3
    return ~((i >= m) & (i < 2 * m) & (j >= m))


def u_shape(n=3, nz=1, lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0)):
    """A U in the xy-plane, open towards +y: arms x < 1/3 and x > 2/3, joined by the bottom row y < 1/3.

    A ray along x at y > 1/3 leaves the first arm and re-enters the mesh in the second.
    """
    return grid_cells_mesh(u_shape_cells(n, nz), lo, hi)


def single_tet():
    """One positively oriented, irregular tet (no face is axis-aligned, so rays along the axes are generic)."""
    points = np.array([[0.1, 0.05, 0.0],
                       [1.0, 0.2, 0.15],
                       [0.3, 0.95, 0.1],
                       [0.35, 0.3, 1.05]], dtype=np.float64)
    return points, orient_positive(points, np.array([[0, 1, 2, 3]], dtype=np.int64))


def two_tets():
    """Two tets sharing the face (1, 2, 3); vertices 0 and 4 lie on opposite sides of it along z."""
    points = np.array([[0.35, 0.4, -0.6],
                       [0.0, 0.0, 0.1],
                       [1.0, 0.1, 0.0],
                       [0.2, 1.0, 0.2],
                       [0.45, 0.35, 1.1]], dtype=np.float64)
    tets = np.array([[0, 1, 2, 3], [4, 1, 2, 3]], dtype=np.int64)
    return points, orient_positive(points, tets)


def random_delaunay(rng, n_points, box=((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)), *, corners=True, jitter=None,
                    min_rel_volume=1e-12):
    """scipy.spatial.Delaunay of n_points random points in box (plus its corners, so the hull is the box).

    corners=False leaves the hull random. jitter=None draws the points uniformly; jitter=j instead puts about
    n_points points on a regular lattice of cell centres and moves each by j*spacing*U(-1/2, 1/2) per axis
    (near-cospherical input: slivers).
    Qhull may emit flat tets for (near-)degenerate input; tets with |6V| <= min_rel_volume * (longest edge)^3
    are dropped (they have no interior for a ray to cross); uniform random input rarely has any.
    """
    lo, hi = (np.asarray(b, dtype=np.float64) for b in box)
    if jitter is None:
        pts = lo + (hi - lo) * rng.random((n_points, 3))
    else:
        k = max(1, int(round(n_points ** (1.0 / 3.0))))
        c = (np.arange(k) + 0.5) / k
        lat = np.stack(np.meshgrid(c, c, c, indexing="ij"), axis=-1).reshape(-1, 3)
        lat = lat + jitter / k * (rng.random(lat.shape) - 0.5)
        pts = lo + (hi - lo) * lat
    if corners:
        cube = np.array(list(itertools.product((0.0, 1.0), repeat=3)))
        pts = np.vstack([lo + (hi - lo) * cube, pts])
    tets = scipy.spatial.Delaunay(pts).simplices.astype(np.int64)
    p = pts[tets]
    edges = p[:, [1, 2, 3, 2, 3, 3]] - p[:, [0, 0, 0, 1, 1, 2]]
    longest = np.sqrt((edges ** 2).sum(-1).max(-1))
    keep = np.abs(signed_volumes(pts, tets)) > min_rel_volume * longest ** 3
    return pts, orient_positive(pts, tets[keep])


def random_tf(rng, s_min, s_max, n_color, n_ext, tau_max):
    """A random transfer-function dict whose control points lie strictly inside (s_min, s_max).

    Colours are uniform in [0, 1], extinctions uniform in [0, tau_max]; so segments spanning the scalar
    range are split inside cells and both clamped ends are exercised.
    """
    def knots(n):
        return np.sort(s_min + (s_max - s_min) * (0.05 + 0.9 * rng.random(n)))

    cs = knots(n_color)
    es = knots(n_ext)
    color = np.column_stack([cs, rng.random((n_color, 3))])
    ext = np.column_stack([es, tau_max * rng.random(n_ext)])
    return {"color": color.tolist(), "extinction": ext.tolist()}
