"""Validate a reader's MeshData and build the device layout: (x,y,z,s) points in the kernels' precision,
oriented int32 tets, face adjacency."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from . import morton
from .deprecated import module_getattr
from .edges import MIN_EDGE_RATIO, min_edge_ratio, precision_warnings  # noqa: F401 (vfray.mesh's names)
from .errors import MeshError
from .faces import CHUNK, EDGES, FACE_VERTS, adjacency
from .precision import SINGLE, Precision
from .precision import get as get_precision
from .readers import MeshData, choose_scalar, load
from .readers.base import cell_to_point as average_to_points
from .readers.base import choose_cell_scalar

__all__ = ["FACE_VERTS", "TetMesh", "prepare", "from_arrays", "load_tet_mesh", "adjacency", "signed_volumes6"]

NAN_POLICIES = ("error", "drop")


@dataclass
class TetMesh:
    """A mesh ready for the device: every array has the dtype and layout the kernels read."""

    points: np.ndarray  # (n,4) in the precision's dtype: x, y, z, scalar (world positions rounded to it)
    tets: np.ndarray  # (m,4) int32, det[(b-a),(c-a),(d-a)] >= 0
    nbr: np.ndarray  # (m,4) int32: neighbour tet*4 + its local face, or -1 on the boundary
    boundary: np.ndarray  # (k,) int32 half-face ids t*4+i with nbr == -1, sorted
    scalar_name: str
    scalar_range: tuple
    bounds: np.ndarray  # (2,3) float64: min corner, max corner
    counts: dict = field(default_factory=dict)
    source: str = "<arrays>"
    # The device's positions: centred on the bounding box in float64 and only then rounded to
    # the kernels' precision (float32 unless `--precision double`), so the small cells of a mesh far
    # from the origin keep their shape (tests/test_extremes.py). Orientation and zero volume are decided on these
    # values, which the device holds.
    shift: np.ndarray | None = None     # (3,) float64: device position = world position - shift
    centred: np.ndarray | None = None   # (n,3) in the precision's dtype
    positions: np.ndarray | None = None  # (n,3) float64 world positions as read
    warnings: list = field(default_factory=list)  # one line each, for the command line to print
    precision: Precision = SINGLE                  # what the arrays were rounded to and decided in
    cell_scalar: np.ndarray | None = None          # (m,) cell data: the scalar of each tet (points' s then 0)
    # (n,) int64: the raw mesh's index of each point (unused points are dropped, so the raw point arrays of
    # other names, e.g. the walls' velocity, reach these points through it); None: the points as given
    point_ids: np.ndarray | None = None
    # The memory order (vfray.morton): device tet k is tet tet_order[k] of the mesh in its own order (after
    # prepare's drops), device point k its point point_order[k]; None: that order itself. What users see
    # (Surface.half_faces, orbit digests) is told in their order through these.
    tet_order: np.ndarray | None = None     # (m,) int32
    point_order: np.ndarray | None = None   # (n,) int32

    @property
    def values(self) -> np.ndarray:
        """The scalar values the image is made of: the tets' (cell data) or the points'."""
        return self.points[:, 3] if self.cell_scalar is None else self.cell_scalar

    def __post_init__(self):
        if self.shift is None:  # built from rounded points alone (tests): centre those
            self.positions = np.asarray(self.points[:, :3], np.float64)
            self.shift = 0.5 * (self.positions.min(axis=0) + self.positions.max(axis=0))
            self.centred = (self.positions - self.shift).astype(self.precision.dtype)

    def user_half_faces(self, half_faces: np.ndarray) -> np.ndarray:
        """HALF_FACES (t*4+i, int64) of the device order named in the mesh's own order of tets."""
        h = np.asarray(half_faces, np.int64)
        return h if self.tet_order is None else self.tet_order[h >> 2].astype(np.int64) * 4 + (h & 3)

    def user_points(self, ids: np.ndarray) -> np.ndarray:
        """Point IDS (int64) of the device order named in the mesh's own order of points."""
        ids = np.asarray(ids, np.int64)
        return ids if self.point_order is None else self.point_order[ids].astype(np.int64)

    def device_points(self, ids: np.ndarray) -> np.ndarray:
        """Point IDS (int64) of the mesh's own order named in the device's (user_points' inverse)."""
        ids = np.asarray(ids, np.int64)
        if self.point_order is None:
            return ids
        inverse = np.empty(len(self.point_order), np.int64)
        inverse[self.point_order] = np.arange(len(self.point_order))
        return inverse[ids]

    def in_user_order(self) -> tuple:
        """(points, tets, cell_scalar) as prepare() made them before the memory order: the arrays of the mesh's
        own numbering (what orbit digests hash, so they do not depend on the order)."""
        points, tets, cells = self.points, self.tets, self.cell_scalar
        if self.point_order is not None:
            points = np.empty_like(self.points)
            points[self.point_order] = self.points
            tets = self.point_order[self.tets]
        if self.tet_order is not None:
            rows = np.empty_like(tets)
            rows[self.tet_order] = tets
            tets = rows
            if cells is not None:
                cells = np.empty_like(self.cell_scalar)
                cells[self.tet_order] = self.cell_scalar
        return points, tets, cells

    def summary(self) -> str:
        c = self.counts
        return (
            f"{self.source}: {c['points']:,} points, {c['tets']:,} tets, {c['faces']:,} faces "
            f"({c['boundary_faces']:,} boundary), scalar {self.scalar_name} "
            f"in [{self.scalar_range[0]:.6g}, {self.scalar_range[1]:.6g}]"
        )


def signed_volumes6(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """det[(b-a),(c-a),(d-a)] (six times the signed volume) in float64 of the coordinates as given, float32
    ones exactly (pass TetMesh.centred: the device's, on which prepare() decides orientation)."""
    return _det6_of(np.asarray(points[:, :3]), np.asarray(tets))


def _det6_of(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """det[(b-a),(c-a),(d-a)] of the tets TETS of POINTS (n, 3), in float64, column by column and a chunk of
    tets at a time (no (m, 4, 3) array): u . (v x w), each sum taken left to right."""
    cols = [np.ascontiguousarray(points[:, k], dtype=np.float64) for k in range(3)]   # gathered as float64
    out = np.empty(len(tets), np.float64)
    for r0 in range(0, len(tets), CHUNK):
        t = [tets[r0:r0 + CHUNK, j].astype(np.intp) for j in range(4)]   # index arrays converted once
        x = [[cols[k][t[j]] for j in range(4)] for k in range(3)]
        u, v, w = ([x[k][j] - x[k][0] for k in range(3)] for j in (1, 2, 3))
        out[r0:r0 + CHUNK] = (u[0] * (v[1] * w[2] - v[2] * w[1]) + u[1] * (v[2] * w[0] - v[0] * w[2])
                              + u[2] * (v[0] * w[1] - v[1] * w[0]))
    return out


def _finite_rows(a: np.ndarray) -> np.ndarray:
    """(n,) bool: the rows of the (n, 3) array A with three finite values (column by column: fast)."""
    return np.isfinite(a[:, 0]) & np.isfinite(a[:, 1]) & np.isfinite(a[:, 2])


def _as_index_array(tets, source: str) -> np.ndarray:
    tets = np.asarray(tets)
    if tets.ndim != 2 or tets.shape[1] != 4:
        raise MeshError(f"tets have shape {tets.shape}, expected (m, 4)", source)
    if tets.dtype.kind in "iu":
        return tets
    if tets.dtype.kind == "f":
        bad = ~np.isfinite(tets) | (tets != np.round(tets)) if tets.size else np.zeros(tets.shape, bool)
        if bad.any():
            cell = int(np.flatnonzero(bad.any(axis=1))[0])
            raise MeshError(f"cell {cell} has a non-integer vertex index {tets[cell].tolist()}", source)
        return tets
    raise MeshError(f"tets have dtype {tets.dtype}, expected integers", source)


def _weld(points: np.ndarray, tol: float) -> np.ndarray:
    """Representative (lowest index) of each cluster of points joined by links shorter than tol."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = len(points)
    pairs = cKDTree(points).query_pairs(r=tol, output_type="ndarray")
    if len(pairs) == 0:
        return np.arange(n)
    graph = coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    rep = np.full(label.max() + 1, n, np.int64)
    np.minimum.at(rep, label, np.arange(n))
    return rep[label]


def _flat_tets_to_flip(tets: np.ndarray, nbr: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """Zero-volume tets whose shared faces wind like their proper neighbours' (a majority vote)."""
    is_flat = np.zeros(len(tets), bool)
    is_flat[flat] = True
    votes = np.zeros(len(flat), np.int64)
    for i in range(4):
        hn = nbr[flat, i]
        ok = hn >= 0
        ok[ok] &= ~is_flat[hn[ok] >> 2]
        t, h = flat[ok], hn[ok]
        a, b, c = (tets[t, FACE_VERTS[i, k]] for k in range(3))
        fv = FACE_VERTS[h & 3]
        a2, b2 = (tets[h >> 2][np.arange(len(h)), fv[:, k]] for k in range(2))
        # opposite winding: the neighbour's face is a rotation of (c, b, a); its first two vertices tell which
        opposite = ((a2 == c) & (b2 == b)) | ((a2 == b) & (b2 == a)) | ((a2 == a) & (b2 == c))
        votes[ok] += np.where(opposite, 1, -1)
    return flat[votes < 0]


def prepare(mesh: MeshData, scalar: str | None = None, *, weld: float | None = None, nan_policy: str = "error",
            precision: str | Precision | None = None, cell_to_point: bool = False,
            order: str = morton.DEFAULT) -> TetMesh:
    """Validate `mesh`, orient its tets and build adjacency. Errors name the file and the first offending cell or point.

    PRECISION (vfray.precision: single, the default, or double) is the kernels': positions are centred in
    float64, then rounded to it, and every decision below is made on the rounded values the device holds.

    - indices out of range, NaN/inf coordinates or scalar (nan_policy="error"), non-manifold faces,
      an empty mesh: MeshError. nan_policy="drop" drops the cells that touch such points.
    - tets with fewer than 4 distinct vertex ids (repeated ids, or collapsed by weld=) are dropped:
      their faces would pair with each other inside one cell.
    - inverted tets are reoriented by swapping local vertices 2 and 3.
    - zero-volume tets (float64 det of the rounded coordinates exactly 0, or two corners at the same
      rounded position; Blunt Fin has 77, host/data/README.md, pitfall 2) are kept and counted. No tolerance: Blunt
      Fin's thinnest real cells (det 1.7e-8) sit close to 1e-12 * diagonal^3 (1.45e-8).
    - weld=TOL merges points closer than TOL (never by default: LOX Post's seam, host/data/README.md pitfall 3).
    - points no tet uses are removed, so bounds and the scalar range are those of the rendered mesh.
    - ORDER "morton" (the default) renumbers tets and points along a space-filling curve (vfray.morton) for
      the device's caches; "input" keeps the mesh's order. Images may differ at ties only.

    Memory: the int32 tets and neighbours, 16 bytes a half-face while faces are matched (vfray.faces), and
    temporaries of a chunk of tets at a time.
    """
    src = mesh.source
    prec = get_precision(precision)
    if nan_policy not in NAN_POLICIES:
        raise ValueError(f"nan_policy must be one of {NAN_POLICIES}, not {nan_policy!r}")
    if order not in morton.ORDERS:
        raise ValueError(f"order must be one of {morton.ORDERS}, not {order!r}")
    points = np.asarray(mesh.points, np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise MeshError(f"points have shape {points.shape}, expected (n, 3)", src)
    tets = _as_index_array(mesh.tets, src)
    n, m = len(points), len(tets)
    if m == 0:
        raise MeshError(f"empty mesh: no cells ({n:,} points)", src)
    if n == 0:
        raise MeshError(f"mesh has {m:,} cells but no points", src)
    name, values, cells = _scalar(mesh, scalar, tets, cell_to_point)
    if n >= 2**31 or 4 * m >= 2**31:
        raise MeshError(f"{n:,} points / {m:,} tets do not fit the device's int32 indices", src)
    _check_indices(tets, n, src)
    tets = tets.astype(np.int32)   # a copy: orientation swaps vertices in place, never in the caller's array
    counts = {"tets_in": m, "dropped_nan": 0, "dropped_collapsed": 0, "welded": 0}
    tets, cells, p32, v32 = _drop_nonfinite(points, values, tets, cells, name, prec, nan_policy, counts, src)
    tets, cells = _drop_collapsed(points, p32, tets, cells, weld, counts, src)
    used = np.zeros(n, bool)
    used[tets.ravel()] = True
    shift, pc32, flat, warnings = _orient(points, p32, tets, used, counts, prec)
    tets, flat, tet_new, point_new = _renumber(tets, flat, used, pc32, order, counts)
    point_ids = np.flatnonzero(used) if point_new is None else np.flatnonzero(used)[point_new]
    tet_names = np.arange(len(tets)) if tet_new is None else tet_new
    nbr, nfaces = _adjacency_oriented(tets, len(point_ids), flat, counts, src, tet_names, point_ids)
    positions = points
    if len(point_ids) < n or point_new is not None:   # the device's points, in its order
        p32, v32, pc32, positions = p32[point_ids], v32[point_ids], pc32[point_ids], points[point_ids]
    cells = None if cells is None or tet_new is None else cells[tet_new]

    pts = np.empty((len(p32), 4), prec.dtype)
    pts[:, :3] = p32
    pts[:, 3] = v32
    boundary = np.flatnonzero(nbr.ravel() < 0).astype(np.int32)
    counts.update(points=len(pts), tets=len(tets), faces=int(nfaces), boundary_faces=len(boundary))
    info = getattr(mesh, "info", {}) or {}
    for k in ("format", "split", "cells_in", "linearised", "ignored", "iblank"):
        if k in info:
            counts[k] = info[k]
    return TetMesh(
        points=np.ascontiguousarray(pts),
        tets=np.ascontiguousarray(tets, dtype=np.int32),
        nbr=np.ascontiguousarray(nbr, dtype=np.int32),
        boundary=boundary,
        scalar_name=name,
        scalar_range=((float(pts[:, 3].min()), float(pts[:, 3].max())) if cells is None
                      else (float(cells.min()), float(cells.max()))),
        bounds=np.array(morton.box(positions), np.float64),
        counts=counts,
        source=src,
        shift=shift,
        centred=np.ascontiguousarray(pc32),
        positions=np.ascontiguousarray(positions),
        warnings=warnings,
        precision=prec,
        cell_scalar=None if cells is None else np.ascontiguousarray(cells, dtype=prec.dtype),
        point_ids=point_ids,
        tet_order=tet_new,
        point_order=point_new,
    )


def _scalar(mesh: MeshData, scalar: str | None, tets: np.ndarray, cell_to_point: bool):
    """0. (name, point values, cell values or None) of the array to render.

    Cell data (one value per tet, its cell's) renders piecewise constant, exactly; CELL_TO_POINT averages
    it to the points first (ParaView's Cell Data to Point Data), and it renders as point data."""
    src, n, m = mesh.source, len(mesh.points), len(tets)
    cell_name, cells = choose_cell_scalar(mesh, scalar), None
    if cell_name is not None:
        cells = np.asarray(mesh.cell_data[cell_name], np.float64)
        if cells.shape != (m,):
            raise MeshError(f"cell array '{cell_name}' has shape {cells.shape}, expected ({m},) for {m} tets", src)
        name = cell_name
        values = average_to_points(mesh, cell_name) if cell_to_point else np.zeros(n)
        if len(cells) and np.nanmin(cells) == np.nanmax(cells):
            said = (f"cell array '{name}' is constant ({float(np.nanmin(cells)):.6g}) over the cells: the image is "
                    "uniform")
            if said not in mesh.info.setdefault("warnings", []):
                mesh.info["warnings"].append(said)
        if cell_to_point:
            cells = None
    else:
        name, values = choose_scalar(mesh, scalar, tets)
    if values.shape != (n,):
        raise MeshError(f"scalar '{name}' has shape {values.shape}, expected ({n},) for {n} points", src)
    return name, values, cells


def _check_indices(tets: np.ndarray, n: int, src: str) -> None:
    """1. indices in range: the first bad cell, by index, is what the user needs to find."""
    if tets.size and 0 <= tets.min() and tets.max() < n:   # as good as always: no (m, 4) masks
        return
    bad = ((tets < 0) | (tets >= n)).any(axis=1)
    if bad.any():
        cell = int(np.flatnonzero(bad)[0])
        raise MeshError(f"cell {cell} has vertex index out of range [0, {n}): {tets[cell].tolist()} "
                        f"({int(bad.sum())} bad cells)", src)


def _drop_nonfinite(points, values, tets, cells, name: str, prec: Precision, nan_policy: str, counts: dict,
                    src: str):
    """2. non-finite coordinates or scalar at points some cell uses (or a non-finite cell value): an error, or
    with nan_policy 'drop' their cells dropped. (tets, cells, p32, v32): p32 and v32 are the points and
    values in the precision's dtype (the names say float32, the default)."""
    n = len(points)
    used = np.zeros(n, bool)
    used[tets.ravel()] = True
    with np.errstate(over="ignore", invalid="ignore"):  # overflow to inf is caught below: the device sees these
        p32 = points.astype(prec.dtype)
        v32 = values.astype(prec.dtype)
    nonfinite = ~(_finite_rows(p32) & np.isfinite(v32)) & used
    if cells is not None:
        with np.errstate(over="ignore"):
            bad = ~np.isfinite(cells.astype(prec.dtype))
        if bad.any():
            if nan_policy == "error":
                raise MeshError(f"{int(bad.sum())} cells have a NaN/inf value of '{name}' (first: tet "
                                f"{int(np.flatnonzero(bad)[0])}; nan_policy='drop' drops them)", src)
            counts["dropped_nan"] += int(bad.sum())
            tets, cells = tets[~bad], cells[~bad]
            used = np.zeros(n, bool)
            used[tets.ravel()] = True
            nonfinite &= used
    if nonfinite.any():
        if nan_policy == "error":
            first = int(np.flatnonzero(nonfinite)[0])
            where = "coordinates" if not np.isfinite(p32[first]).all() else f"scalar '{name}'"
            raise MeshError(f"{int(nonfinite.sum())} points have NaN/inf coordinates or scalar '{name}' (first: "
                            f"point {first}, {where}; nan_policy='drop' drops their cells)", src)
        keep = ~nonfinite[tets].any(axis=1)
        counts["dropped_nan"] += int(len(keep) - keep.sum())
        tets = tets[keep]
        cells = None if cells is None else cells[keep]
    return tets, cells, p32, v32


def _drop_collapsed(points, p32, tets, cells, weld: float | None, counts: dict, src: str):
    """3. optional welding of coincident points, then drop cells left with < 4 distinct ids: (tets, cells)."""
    n = len(points)
    if weld is not None:
        if not weld >= 0:
            raise ValueError(f"weld tolerance must be >= 0, not {weld!r}")
        finite = _finite_rows(p32)
        rep = np.arange(n, dtype=np.int32)
        idx = np.flatnonzero(finite)
        rep[idx] = idx[_weld(points[idx], weld)]
        counts["welded"] = int((rep != np.arange(n)).sum())
        tets = rep[tets]
    distinct = np.ones(len(tets), bool)
    for a, b in EDGES:
        distinct &= tets[:, a] != tets[:, b]
    counts["dropped_collapsed"] = int(len(tets) - distinct.sum())
    if counts["dropped_collapsed"]:
        tets = tets[distinct]
        cells = None if cells is None else cells[distinct]
    counts["dropped_cells"] = counts["dropped_nan"] + counts["dropped_collapsed"]
    if len(tets) == 0:
        raise MeshError(f"no cells left after dropping {counts['dropped_cells']:,} (NaN points or collapsed cells)",
                        src)
    return tets, cells


def _orient(points, p32, tets, used, counts: dict, prec: Precision):
    """4. orientation on the device's coordinates (host/data/README.md pitfall 6: the split mixes signs), in place
    on TETS: (shift, pc32, the zero-volume tets, precision warnings).

    The positions are centred on the used points' bounding box in float64, then rounded to the precision
    (float32 unless double): rounding first would throw away the cells of a mesh far from the origin (at
    1e4 sizes out, float32 keeps 1e-3 of a size). pc32, not p32, is what the device holds."""
    n = len(points)
    finite = _finite_rows(p32)
    lo64, hi64 = morton.box(points[used])
    shift = 0.5 * (lo64 + hi64)
    pc32 = np.zeros((n, 3), prec.dtype)
    pc32[finite] = (points[finite] - shift).astype(prec.dtype)
    p64 = pc32.astype(np.float64)
    det = _det6_of(pc32, tets)
    inverted = det < 0
    tets[inverted] = tets[inverted][:, [0, 1, 3, 2]]
    counts["inverted_fixed"] = int(inverted.sum())
    # Zero volume means det exactly 0 or two coincident corners: with b == c the rounded triple
    # product can come out as +-1e-20 instead of 0 (Blunt Fin's collapsed edge, host/data/README.md pitfall 2). That
    # rounding error is below 1e-12 * diagonal^3, so only cells under that bound need the check.
    lo, hi = morton.box(p64[used])
    diag = float(np.linalg.norm(hi - lo))
    cand = np.flatnonzero(np.abs(det) <= 1e-12 * diag**3)
    corners = p64[tets[cand]]
    zero = det[cand] == 0
    for a, b in EDGES:
        zero |= (corners[:, a] == corners[:, b]).all(axis=1)
    counts["degenerate"] = int(zero.sum())
    warnings = precision_warnings(points - shift, pc32, tets, used, counts, prec)
    return shift, pc32, cand[zero], warnings


def _adjacency_oriented(tets, n: int, flat, counts: dict, src: str, tet_names, point_names):
    """6. adjacency: (nbr, faces); errors name tets and points as TET_NAMES and POINT_NAMES do (the file's own
    numbering).

    A zero-volume tet (FLAT) has no orientation of its own, but its boundary faces must face out of the
    mesh: it is oriented (in place on TETS) so each face it shares with a proper tet winds opposite to
    that tet's."""
    nbr, nfaces = adjacency(tets, n, src, tet_names=tet_names, point_names=point_names)
    if flat.size:
        flip = _flat_tets_to_flip(tets, nbr, flat)
        if flip.size:
            tets[flip] = tets[flip][:, [0, 1, 3, 2]]
            _swap_faces_2_3(nbr, flip)
        counts["degenerate_reoriented"] = int(flip.size)
    return nbr, nfaces


def _swap_faces_2_3(nbr: np.ndarray, flip: np.ndarray) -> None:
    """NBR after the tets FLIP swapped local vertices 2 and 3, in place: their faces 2 and 3 trade places (the
    same vertex sets, so the pairing is the one adjacency() would find again). Half-face h becomes f(h), f
    swapping 2 and 3 on the flipped tets; only their rows and the entries that point into them move."""
    is_flip = np.zeros(len(nbr), bool)
    is_flip[flip] = True

    def f(h):
        return np.where((h >= 0) & is_flip[h >> 2] & ((h & 3) >= 2), h ^ 1, h)

    flat = nbr.reshape(-1)
    own = (flip.astype(np.int64)[:, None] * 4 + np.arange(4)).ravel()
    touched = np.unique(np.concatenate([own, flat[own][flat[own] >= 0]]))
    values = flat[touched].copy()
    flat[f(touched)] = f(values)


def _renumber(tets, flat, used, pc32, order: str, counts: dict):
    """5. the points no tet uses dropped and, with ORDER "morton", tets and points along the curve (vfray.morton),
    in one pass over the tets: (tets, flat, tet_order, point_order). The orders are None for the mesh's own."""
    counts["unused_points"] = int(len(used) - used.sum())
    own = (np.cumsum(used) - 1).astype(np.int32)   # each used point's index among the used
    if order == "input":
        return (own[tets] if counts["unused_points"] else tets), flat, None, None
    kept = pc32[used]
    point_new = morton.point_order(kept)
    tet_new = morton.tet_order(pc32, tets, *morton.box(kept))
    tets = morton.renumber(tets, tet_new, morton.inverse(point_new)[own])
    return tets, morton.inverse(tet_new)[flat], tet_new, point_new


def from_arrays(points, tets, scalar, name: str = "scalar", **prepare_kwargs) -> TetMesh:
    """prepare() for in-memory arrays (tests, scripts): points (n,3), tets (m,4), scalar (n,)."""
    points = np.asarray(points, np.float64)
    scalar = np.asarray(scalar, np.float64)
    source = prepare_kwargs.pop("source", "<arrays>")
    mesh = MeshData(points, np.asarray(tets), {name: scalar}, source, {"format": "arrays"})
    return prepare(mesh, name, **prepare_kwargs)


def load_tet_mesh(path, *, q=None, mode=None, scalar=None, weld=None, nan_policy="error",
                  precision=None, order=morton.DEFAULT) -> TetMesh:
    """load() then prepare(): the one call the command line and the benchmarks use."""
    return prepare(load(os.fspath(path), q=q, mode=mode), scalar, weld=weld, nan_policy=nan_policy,
                   precision=precision, order=order)


__getattr__ = module_getattr("vfray.mesh", {"Mesh": ("vfray.readers.MeshData", MeshData)})
