"""Whether a precision's positions hold a mesh's cells: its smallest edge against its extent, measured at
preparation (vfray.mesh.prepare) into its counts and warnings."""

from __future__ import annotations

import numpy as np

from .faces import CHUNK, EDGES
from .precision import SINGLE, Precision

# Below this smallest edge (a fraction of the extent after centring), float32 positions no longer
# hold the cells: an edge is then fewer than 2^7 float32 steps long (the bound tests/test_extremes.py checks).
MIN_EDGE_RATIO = 2.0**-16


def min_edge_ratio(precision: Precision) -> float:
    """MIN_EDGE_RATIO for PRECISION: an edge of 2^7 steps of its mantissa (float64: 2^-45)."""
    return 2.0 ** (7 - np.finfo(precision.dtype).nmant)


def precision_warnings(centred: np.ndarray, pc32: np.ndarray, tets: np.ndarray, used: np.ndarray,
                        counts: dict, prec: Precision = SINGLE) -> list[str]:
    """Measure the smallest edge against the extent (float64, after centring) into COUNTS; a one-line
    warning where the precision's positions (PC32) cannot hold it. Those find the candidates fast (a tet
    whose shortest edge is within 4x of the shortest, or one that rounding collapsed); float64 measures
    them. Edges of length 0 in float64 are degenerate cells, counted apart."""
    if not len(tets):
        return []
    limit = min_edge_ratio(prec)
    extent = float(np.abs(centred[used]).max())
    shortest = np.full(len(tets), np.inf, pc32.dtype)
    collapsed = np.zeros(len(tets), bool)
    for r0 in range(0, len(tets), CHUNK):
        t = np.ascontiguousarray(tets[r0:r0 + CHUNK].T, dtype=np.intp)   # (4, chunk): index rows converted once
        cols = [pc32[:, k][t] for k in range(3)]  # (4, chunk) per coordinate: fast rows
        low, zeros = shortest[r0:r0 + CHUNK], collapsed[r0:r0 + CHUNK]
        for a, b in EDGES:
            with np.errstate(over="ignore"):   # a square past float32's range is an edge far from the shortest: inf
                l2 = sum(np.square(c[a] - c[b]) for c in cols)
            zero = l2 == 0
            zeros |= zero
            np.minimum(low, np.where(zero, np.inf, l2), out=low)
    if not collapsed.any() and extent > 0 and float(shortest.min()) ** 0.5 >= 4 * limit * extent:
        counts["min_edge_ratio"] = float(shortest.min()) ** 0.5 / extent  # far from the limit: the precision suffices
        return []
    cand = collapsed | (shortest <= 4 * shortest.min())
    c64 = centred[tets[cand]]
    l64 = np.stack([np.linalg.norm(c64[:, a] - c64[:, b], axis=1) for a, b in EDGES])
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
