"""Validate a reader's MeshData and build the device layout: (x,y,z,s) points in the kernels' precision,
oriented int32 tets, face adjacency."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from .deprecated import module_getattr
from .errors import MeshError
from .precision import SINGLE, Precision
from .precision import get as get_precision
from .readers import MeshData, choose_scalar, load
from .readers.base import cell_to_point as average_to_points
from .readers.base import choose_cell_scalar

__all__ = ["FACE_VERTS", "TetMesh", "prepare", "from_arrays", "load_tet_mesh", "adjacency", "signed_volumes6"]

# Face i is opposite vertex i; listed counter-clockwise seen from outside for a positive tet.
FACE_VERTS = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])
NAN_POLICIES = ("error", "drop")
_PAIRS = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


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

    @property
    def values(self) -> np.ndarray:
        """The scalar values the image is made of: the tets' (cell data) or the points'."""
        return self.points[:, 3] if self.cell_scalar is None else self.cell_scalar

    def __post_init__(self):
        if self.shift is None:  # built from rounded points alone (tests): centre those
            self.positions = np.asarray(self.points[:, :3], np.float64)
            self.shift = 0.5 * (self.positions.min(axis=0) + self.positions.max(axis=0))
            self.centred = (self.positions - self.shift).astype(self.precision.dtype)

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
    p = np.asarray(points[:, :3]).astype(np.float64)
    return _det6(p[np.asarray(tets)])


def _det6(corners: np.ndarray) -> np.ndarray:
    a = corners[:, 0]
    u, v, w = corners[:, 1] - a, corners[:, 2] - a, corners[:, 3] - a
    return np.einsum("ij,ij->i", u, np.cross(v, w))


def _face_triples(tets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sorted vertex ids (lo, mid, hi) of every half-face t*4+i."""
    tets = tets.astype(np.int64, copy=False)
    a, b, c = (tets[:, FACE_VERTS[:, j]].ravel() for j in range(3))
    # min/max arithmetic sorts the triples several times faster than np.sort(axis=1)
    lo = np.minimum(np.minimum(a, b), c)
    hi = np.maximum(np.maximum(a, b), c)
    return lo, a + b + c - lo - hi, hi


def adjacency(tets: np.ndarray, n_points: int, source: str = "<arrays>") -> tuple[np.ndarray, int]:
    """Pair the half-faces of `tets` with equal vertex sets: (nbr (m,4) int64, number of unique faces).

    A triangle used by more than two tets, or two tets with the same vertices, is a MeshError.
    """
    m = len(tets)
    lo, mid, hi = _face_triples(tets)
    if n_points < 2**21:  # three 21-bit ids pack into one int64 key: one argsort
        key = (lo << 42) | (mid << 21) | hi
        order = np.argsort(key, kind="stable")
        sk = key[order]
        new = np.empty(len(sk), bool)
        new[:1] = True
        np.not_equal(sk[1:], sk[:-1], out=new[1:])
    else:  # ids too large to pack: lexsort on the three columns instead
        order = np.lexsort((hi, mid, lo))
        new = np.zeros(len(order), bool)
        new[:1] = True
        for col in (lo, mid, hi):
            sc = col[order]
            new[1:] |= sc[1:] != sc[:-1]
    starts = np.flatnonzero(new)
    sizes = np.diff(np.append(starts, len(order)))
    if sizes.size and sizes.max() > 2:
        bad = np.flatnonzero(sizes > 2)
        s0 = starts[bad[0]]
        hfs = np.sort(order[s0 : s0 + sizes[bad[0]]])
        verts = (int(lo[hfs[0]]), int(mid[hfs[0]]), int(hi[hfs[0]]))
        raise MeshError(
            f"non-manifold mesh: face {verts} is shared by {len(hfs)} tets {[int(h) // 4 for h in hfs]} "
            f"({len(bad)} such face{'s' if len(bad) > 1 else ''})",
            source,
        )
    nbr = np.full(4 * m, -1, np.int64)
    pairs = starts[sizes == 2]
    h0, h1 = order[pairs], order[pairs + 1]
    nbr[h0] = h1
    nbr[h1] = h0
    nbr = nbr.reshape(m, 4)
    # Two faces of a tet span all four of its vertices, so two tets that share two faces are the
    # same cell twice: every face of the pair would look interior, and rays would loop between them.
    other = nbr >> 2  # the neighbour tet; -1 stays -1 on the boundary
    dup = np.zeros(m, bool)
    for i in range(3):
        for j in range(i + 1, 4):
            dup |= (other[:, i] == other[:, j]) & (other[:, i] >= 0)
    if dup.any():
        t = int(np.flatnonzero(dup)[0])
        u = int(next(x for x in other[t] if x >= 0 and (other[t] == x).sum() > 1))
        raise MeshError(f"cells {min(t, u)} and {max(t, u)} have the same four vertices "
                        f"({int(dup.sum())} duplicated cells)", source)
    return nbr, len(starts)


def _as_index_array(tets, source: str) -> np.ndarray:
    tets = np.asarray(tets)
    if tets.ndim != 2 or tets.shape[1] != 4:
        raise MeshError(f"tets have shape {tets.shape}, expected (m, 4)", source)
    if tets.dtype.kind in "iu":
        return tets.astype(np.int64)
    if tets.dtype.kind == "f":
        bad = ~np.isfinite(tets) | (tets != np.round(tets)) if tets.size else np.zeros(tets.shape, bool)
        if bad.any():
            cell = int(np.flatnonzero(bad.any(axis=1))[0])
            raise MeshError(f"cell {cell} has a non-integer vertex index {tets[cell].tolist()}", source)
        return tets.astype(np.int64)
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
            precision: str | Precision | None = None, cell_to_point: bool = False) -> TetMesh:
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
    """
    src = mesh.source
    prec = get_precision(precision)
    if nan_policy not in NAN_POLICIES:
        raise ValueError(f"nan_policy must be one of {NAN_POLICIES}, not {nan_policy!r}")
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
    counts = {"tets_in": m, "dropped_nan": 0, "dropped_collapsed": 0, "welded": 0}
    tets, cells, p32, v32 = _drop_nonfinite(points, values, tets, cells, name, prec, nan_policy, counts, src)
    tets, cells = _drop_collapsed(points, p32, tets, cells, weld, counts, src)
    used = np.zeros(n, bool)
    used[tets.ravel()] = True
    shift, pc32, flat, warnings = _orient(points, p32, tets, used, counts, prec)
    nbr, nfaces = _adjacency_oriented(tets, n, flat, counts, src)
    tets, p32, v32, pc32, positions = _drop_unused(tets, used, p32, v32, pc32, points, counts)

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
        bounds=np.array([points[used].min(axis=0), points[used].max(axis=0)], np.float64),
        counts=counts,
        source=src,
        shift=shift,
        centred=np.ascontiguousarray(pc32),
        positions=np.ascontiguousarray(positions),
        warnings=warnings,
        precision=prec,
        cell_scalar=None if cells is None else np.ascontiguousarray(cells, dtype=prec.dtype),
        point_ids=np.flatnonzero(used),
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
    nonfinite = ~(np.isfinite(p32).all(axis=1) & np.isfinite(v32)) & used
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
        finite = np.isfinite(p32).all(axis=1)
        rep = np.arange(n)
        idx = np.flatnonzero(finite)
        rep[idx] = idx[_weld(points[idx], weld)]
        counts["welded"] = int((rep != np.arange(n)).sum())
        tets = rep[tets]
    distinct = np.ones(len(tets), bool)
    for a, b in _PAIRS:
        distinct &= tets[:, a] != tets[:, b]
    counts["dropped_collapsed"] = int(len(tets) - distinct.sum())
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
    finite = np.isfinite(p32).all(axis=1)
    lo64, hi64 = points[used].min(axis=0), points[used].max(axis=0)
    shift = 0.5 * (lo64 + hi64)
    pc32 = np.zeros((n, 3), prec.dtype)
    pc32[finite] = (points[finite] - shift).astype(prec.dtype)
    p64 = pc32.astype(np.float64)
    det = _det6(p64[tets])
    inverted = det < 0
    tets[inverted] = tets[inverted][:, [0, 1, 3, 2]]
    counts["inverted_fixed"] = int(inverted.sum())
    # Zero volume means det exactly 0 or two coincident corners: with b == c the rounded triple
    # product can come out as +-1e-20 instead of 0 (Blunt Fin's collapsed edge, host/data/README.md pitfall 2). That
    # rounding error is below 1e-12 * diagonal^3, so only cells under that bound need the check.
    diag = float(np.linalg.norm(p64[used].max(axis=0) - p64[used].min(axis=0)))
    cand = np.flatnonzero(np.abs(det) <= 1e-12 * diag**3)
    corners = p64[tets[cand]]
    zero = det[cand] == 0
    for a, b in _PAIRS:
        zero |= (corners[:, a] == corners[:, b]).all(axis=1)
    counts["degenerate"] = int(zero.sum())
    warnings = _precision_warnings(points - shift, pc32, tets, used, counts, prec)
    return shift, pc32, cand[zero], warnings


def _adjacency_oriented(tets, n: int, flat, counts: dict, src: str):
    """5. adjacency (before compaction, so error messages carry the file's own vertex ids): (nbr, faces).

    A zero-volume tet (FLAT) has no orientation of its own, but its boundary faces must face out of the
    mesh: it is oriented (in place on TETS) so each face it shares with a proper tet winds opposite to
    that tet's."""
    nbr, nfaces = adjacency(tets, n, src)
    if flat.size:
        flip = _flat_tets_to_flip(tets, nbr, flat)
        if flip.size:
            tets[flip] = tets[flip][:, [0, 1, 3, 2]]
            nbr, nfaces = adjacency(tets, n, src)
        counts["degenerate_reoriented"] = int(flip.size)
    return nbr, nfaces


def _drop_unused(tets, used, p32, v32, pc32, points, counts: dict):
    """6. drop unused points and renumber: (tets, p32, v32, pc32, points)."""
    counts["unused_points"] = int(len(used) - used.sum())
    if counts["unused_points"]:
        renum = np.cumsum(used) - 1
        tets = renum[tets]
        p32, v32, pc32, points = p32[used], v32[used], pc32[used], points[used]
    return tets, p32, v32, pc32, points


# Below this smallest edge (a fraction of the extent after centring), float32 positions no longer
# hold the cells: an edge is then fewer than 2^7 float32 steps long (the bound tests/test_extremes.py checks).
MIN_EDGE_RATIO = 2.0**-16


def min_edge_ratio(precision: Precision) -> float:
    """MIN_EDGE_RATIO for PRECISION: an edge of 2^7 steps of its mantissa (float64: 2^-45)."""
    return 2.0 ** (7 - np.finfo(precision.dtype).nmant)


def _precision_warnings(centred: np.ndarray, pc32: np.ndarray, tets: np.ndarray, used: np.ndarray,
                        counts: dict, prec: Precision = SINGLE) -> list[str]:
    """Measure the smallest edge against the extent (float64, after centring) into COUNTS; a one-line
    warning where the precision's positions (PC32) cannot hold it. Those find the candidates fast (a tet
    whose shortest edge is within 4x of the shortest, or one that rounding collapsed); float64 measures
    them. Edges of length 0 in float64 are degenerate cells, counted apart."""
    if not len(tets):
        return []
    limit = min_edge_ratio(prec)
    extent = float(np.abs(centred[used]).max())
    cols = [np.ascontiguousarray(pc32[:, k][tets].T) for k in range(3)]  # (4, m) per coordinate: fast rows
    shortest = np.full(len(tets), np.inf, pc32.dtype)
    collapsed = np.zeros(len(tets), bool)
    for a, b in _PAIRS:
        with np.errstate(over="ignore"):   # a square past float32's range is an edge far from the shortest: inf
            l2 = sum(np.square(c[a] - c[b]) for c in cols)
        zero = l2 == 0
        collapsed |= zero
        np.minimum(shortest, np.where(zero, np.inf, l2), out=shortest)
    if not collapsed.any() and extent > 0 and float(shortest.min()) ** 0.5 >= 4 * limit * extent:
        counts["min_edge_ratio"] = float(shortest.min()) ** 0.5 / extent  # far from the limit: the precision suffices
        return []
    cand = collapsed | (shortest <= 4 * shortest.min())
    c64 = centred[tets[cand]]
    l64 = np.stack([np.linalg.norm(c64[:, a] - c64[:, b], axis=1) for a, b in _PAIRS])
    l64 = l64[l64 > 0]
    if not (extent > 0 and l64.size):
        return []
    smallest = float(l64.min())
    ratio = smallest / extent
    counts["min_edge_ratio"] = ratio
    if ratio >= limit:
        return []
    if prec.double:
        return [f"the smallest edge is {ratio:.2g} of the mesh's extent ({smallest:.3g} in {extent:.3g}), below "
                f"2^-45 = {limit:.2g}: even float64 positions cannot hold such cells, and the image may be wrong "
                "where they are"]
    return [f"the smallest edge is {ratio:.2g} of the mesh's extent ({smallest:.3g} in {extent:.3g}), below "
            f"2^-16 = {limit:.2g}: float32 positions cannot hold such cells, and the image may be wrong "
            "where they are; render with --precision double"]


def from_arrays(points, tets, scalar, name: str = "scalar", **prepare_kwargs) -> TetMesh:
    """prepare() for in-memory arrays (tests, scripts): points (n,3), tets (m,4), scalar (n,)."""
    points = np.asarray(points, np.float64)
    scalar = np.asarray(scalar, np.float64)
    source = prepare_kwargs.pop("source", "<arrays>")
    mesh = MeshData(points, np.asarray(tets), {name: scalar}, source, {"format": "arrays"})
    return prepare(mesh, name, **prepare_kwargs)


def load_tet_mesh(path, *, q=None, mode=None, scalar=None, weld=None, nan_policy="error",
                  precision=None) -> TetMesh:
    """load() then prepare(): the one call the command line and the benchmarks use."""
    return prepare(load(os.fspath(path), q=q, mode=mode), scalar, weld=weld, nan_policy=nan_policy,
                   precision=precision)


__getattr__ = module_getattr("vfray.mesh", {"Mesh": ("vfray.readers.MeshData", MeshData)})
