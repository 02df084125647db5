"""Named views of a mesh and the camera verbs (azimuth, elevation, zoom): the first picture shows the data.

A view looks at the mesh along an axis or the (+1, +1, +1) diagonal and frames its whole silhouette. The
default is the view whose orthographic silhouette is largest: a mesh seen edge-on (the SLAC pillbox's
wedge from +z) shows nothing, the same mesh seen broadside shows it all.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import CameraError

__all__ = ["VIEWS", "AUTO_ORDER", "DEFAULT", "framing", "auto_view", "silhouette_area", "boundary_triangles"]

# name -> (direction from the centre to the eye, up): `+z` looks toward -z with +y up, and so on.
VIEWS = {
    "+z": ((0, 0, 1), (0, 1, 0)), "-z": ((0, 0, -1), (0, 1, 0)),
    "+y": ((0, 1, 0), (0, 0, 1)), "-y": ((0, -1, 0), (0, 0, 1)),
    "+x": ((1, 0, 0), (0, 0, 1)), "-x": ((-1, 0, 0), (0, 0, 1)),
    "iso": ((1, 1, 1), (0, 0, 1)),
}
DEFAULT = "auto"
# The candidates of the default view, and the order that breaks ties (a view and its opposite have the
# same orthographic silhouette).
AUTO_ORDER = ("+z", "+y", "+x", "iso")
# Areas within this fraction of the largest tie: the silhouette is measured on a grid of SILHOUETTE_GRID
# cells across the mesh's bounding sphere, whose error is about a cell along the outline.
TIE = 0.02
SILHOUETTE_GRID = 160
MARGIN = 1.05   # the framing's room around the silhouette


def _frame(direction, up):
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    f = -d
    r = np.cross(f, np.asarray(up, np.float64))
    r /= np.linalg.norm(r)
    return f, r, np.cross(r, f)


def boundary_triangles(tm) -> np.ndarray:
    """(k, 3, 3) float64 world corners of the boundary faces of TM (a prepared TetMesh)."""
    from .mesh import FACE_VERTS

    b = np.asarray(tm.boundary, np.int64)
    verts = np.asarray(tm.tets, np.int64)[b // 4][np.arange(len(b))[:, None], FACE_VERTS[b % 4]]
    return np.asarray(tm.positions, np.float64)[verts]


def silhouette_area(triangles: np.ndarray, direction, up, cell: float) -> float:
    """The area of the orthographic silhouette of TRIANGLES ((k, 3, 3) world corners: a mesh's boundary)
    seen along DIRECTION, measured by the pixel centres of a grid of CELL-sized squares that some triangle
    covers. Vectorised over (triangle, pixel) pairs of each triangle's box: no loop over triangles."""
    _, r, u = _frame(direction, up)
    if not len(triangles):
        return 0.0
    xy = np.stack([triangles @ r, triangles @ u], axis=-1) / cell            # (k, 3, 2) in grid units
    xy -= xy.reshape(-1, 2).min(axis=0)
    lo = np.ceil(xy.min(axis=1) - 0.5).astype(np.int64)                      # first pixel centre inside the box
    hi = np.floor(xy.max(axis=1) - 0.5).astype(np.int64)
    n = np.maximum(hi - lo + 1, 0)
    count = n[:, 0] * n[:, 1]
    tri = np.repeat(np.arange(len(xy)), count)
    k = np.arange(len(tri)) - np.repeat(np.cumsum(count) - count, count)
    px = lo[tri, 0] + k % np.maximum(n[tri, 0], 1)
    py = lo[tri, 1] + k // np.maximum(n[tri, 0], 1)
    c = np.stack([px + 0.5, py + 0.5], axis=1)
    a, b, d = xy[tri, 0], xy[tri, 1], xy[tri, 2]

    def edge(p, q):
        return (q[:, 0] - p[:, 0]) * (c[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (c[:, 0] - p[:, 0])

    e0, e1, e2 = edge(a, b), edge(b, d), edge(d, a)
    inside = ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))
    width = int(hi[:, 0].max()) + 2 if len(hi) else 1
    covered = np.unique(py[inside] * width + px[inside])
    return float(len(covered)) * cell * cell


def _radius(bounds) -> tuple[np.ndarray, float]:
    lo, hi = np.asarray(bounds, np.float64)
    return 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo)) or 1.0


def framing(tm, name: str, width: int, height: int, *, fov: float | None = None) -> dict:
    """Camera arguments (eye, center, up, ortho or fov) of view NAME (VIEWS, or 'auto': the largest
    silhouette) framing the whole of TM (a prepared TetMesh): orthographic, or perspective with FOV degrees
    from far enough to see all of it."""
    if name == DEFAULT:
        name = auto_view(tm)
    if name not in VIEWS:
        raise CameraError(f"unknown view '{name}'; views: {', '.join([DEFAULT, *VIEWS])}")
    direction, up = VIEWS[name]
    f, r, u = _frame(direction, up)
    centre, radius = _radius(tm.bounds)
    pts = np.asarray(tm.positions, np.float64)
    # the projected box of the points: centred on it and fitted to the frame's aspect
    x, y = (pts - centre) @ r, (pts - centre) @ u
    mid = centre + 0.5 * (x.max() + x.min()) * r + 0.5 * (y.max() + y.min()) * u
    half = max(0.5 * (y.max() - y.min()), 0.5 * (x.max() - x.min()) * height / width) * MARGIN or radius
    if fov is None:
        return {"eye": mid - 2.0 * radius * f, "center": mid, "up": up, "ortho": half}
    # perspective: the bounding sphere inside the narrower of the two angles
    t = math.tan(math.radians(fov) / 2) * min(1.0, width / height)
    dist = radius * MARGIN * math.sqrt(1 + 1 / (t * t))
    return {"eye": mid - dist * f, "center": mid, "up": up, "fov": fov}


def auto_view(tm) -> str:
    """The name of the view (AUTO_ORDER) with the largest orthographic silhouette of TM; ties (areas within
    TIE of the largest) go to the first in AUTO_ORDER."""
    tris = boundary_triangles(tm)
    _, radius = _radius(tm.bounds)
    cell = 2 * radius / SILHOUETTE_GRID
    areas = [silhouette_area(tris, *VIEWS[n], cell) for n in AUTO_ORDER]
    best = max(areas)
    return next(n for n, a in zip(AUTO_ORDER, areas) if a >= (1 - TIE) * best)
