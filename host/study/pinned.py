"""The study's own transfer function: `vfray render`'s default of December 2026, frozen here.

A benchmark must not move when a default does (the pictures issue changes `tf.default_for`):
this copy stays as it was, whatever the renderer's default becomes.  Cool-to-warm colour over the
1st-99th percentile of the mesh's scalars; extinction rising with the percentile rank to an
optical depth of 6 across the bounding-box diagonal."""

from __future__ import annotations

import numpy as np

from ..tf import TransferFunction

# (t, r, g, b): the colour ramp over [q1, q99]
RAMP = ((0.0, 0.230, 0.299, 0.754), (0.25, 0.552, 0.690, 0.996), (0.5, 0.866, 0.866, 0.866),
        (0.75, 0.956, 0.604, 0.486), (1.0, 0.706, 0.016, 0.150))
PERCENTILES = (1, 5, 25, 50, 75, 95, 99)
EXTINCTION = (0.0, 0.01, 0.03, 0.08, 0.2, 0.6, 1.0)   # fraction of the top extinction at each percentile
OPTICAL_DEPTH = 6.0                                     # across the bounding-box diagonal, at the top


def pinned_tf(mesh) -> TransferFunction:
    """The study's transfer function of a TetMesh."""
    values = np.asarray(mesh.points[:, 3], dtype=np.float64)
    lo, hi = (float(v) for v in mesh.scalar_range)
    if values.size:
        q = np.percentile(values, PERCENTILES)
    else:
        q = lo + (hi - lo) * np.asarray(PERCENTILES, dtype=np.float64) / 100.0
    if not q[-1] > q[0]:
        q = q[0] + np.linspace(0.0, 1.0, len(q))
    q = np.maximum.accumulate(q)
    span = q[-1] - q[0]
    color = np.array([[q[0] + t * span, r, g, b] for t, r, g, b in RAMP])
    diag = float(np.linalg.norm(np.asarray(mesh.bounds[1]) - np.asarray(mesh.bounds[0])))
    ext = np.column_stack([q, OPTICAL_DEPTH / max(diag, 1e-30) * np.asarray(EXTINCTION)])
    return TransferFunction(color, ext)
