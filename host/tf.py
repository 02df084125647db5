"""Transfer functions: JSON in, validated, merged into one breakpoint table for the kernels."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from .deprecated import renamed
from .errors import TransferFunctionError, UsageError

# Cool-to-warm (Moreland 2009) colour map, sampled at 5 points.
COOL_TO_WARM = [
    (0.0, 0.230, 0.299, 0.754),
    (0.25, 0.552, 0.690, 0.996),
    (0.5, 0.866, 0.866, 0.866),
    (0.75, 0.956, 0.604, 0.486),
    (1.0, 0.706, 0.016, 0.150),
]


@dataclasses.dataclass
class TransferFunction:
    """Two piecewise-linear functions of the scalar: colour (r, g, b) and extinction tau (per unit length)."""

    color: np.ndarray       # (nc, 4): s, r, g, b
    extinction: np.ndarray  # (ne, 2): s, tau

    def breakpoints(self, dtype=np.float32) -> tuple[np.ndarray, np.ndarray]:
        """Merged table: non-decreasing s (K,) and (K, 4) (r, g, b, tau) at each, in DTYPE (the kernels').

        Between consecutive merged breakpoints both functions are linear, so the kernel
        can split each segment at these and integrate every piece exactly.  A control
        point repeated in either function is a step: the table then holds s twice, with
        the values from the left and from the right (a zero-width interval between)."""
        su = np.unique(np.concatenate([self.color[:, 0], self.extinction[:, 0]]))
        cl, cr = _one_sided(self.color, su)
        el, er = _one_sided(self.extinction, su)
        left = np.concatenate([cl, el], axis=1)
        right = np.concatenate([cr, er], axis=1)
        step = np.any(left != right, axis=1)
        s = np.repeat(su, np.where(step, 2, 1))
        vals = np.empty((len(s), 4))
        pos = np.cumsum(np.where(step, 2, 1)) - 1          # index of each s's right value
        vals[pos] = right
        vals[pos - step] = left                             # == pos where there is no step
        return s.astype(dtype), vals.astype(dtype)

    def evaluate(self, s) -> np.ndarray:
        """(…, 4) r, g, b, tau at scalar values s (clamped at the ends), float64."""
        s = np.asarray(s, dtype=np.float64)
        rgb = [np.interp(s, self.color[:, 0], self.color[:, k]) for k in (1, 2, 3)]
        return np.stack(rgb + [np.interp(s, self.extinction[:, 0], self.extinction[:, 1])], axis=-1)

    def to_dict(self) -> dict:
        return {"color": self.color.tolist(), "extinction": self.extinction.tolist()}

    @classmethod
    def from_dict(cls, data, where: str = "transfer function") -> TransferFunction:
        """{"color": [[s, r, g, b], ...], "extinction": [[s, tau], ...]} (tau per world unit), checked."""
        return from_dict(data, where)

    @classmethod
    def from_json(cls, path, mesh=None, *, range=None, unit_distance=None) -> TransferFunction:
        """The same dict from a JSON file, or a ParaView preset file (see from_paraview; MESH, RANGE and
        UNIT_DISTANCE are for those)."""
        return load(path, mesh, range=range, unit_distance=unit_distance)

    @classmethod
    def from_paraview(cls, source, mesh=None, *, range=None, unit_distance=None, name=None) -> TransferFunction:
        """A colormap preset exported from ParaView (its JSON preset format; vfray.paraview says how each part
        maps): SOURCE a path (`presets.json#Name` picks a preset, else the first) or the parsed JSON. RANGE
        (LO, HI) rescales the preset's x values onto it (default: used as they are); opacities o per
        UNIT_DISTANCE (default: MESH's average cell size) become tau = -ln(1 - o) / D."""
        from . import paraview

        return cls(*paraview.load(source, mesh, range=range, unit_distance=unit_distance, name=name))

    @classmethod
    def preset(cls, name: str, mesh, range=None, opacity: str = "ramp", unit_distance: float | None = None
               ) -> TransferFunction:
        """Matplotlib's colormap NAME (sampled to at most 32 knots) over RANGE (default: the mesh's scalar
        range), with OPACITY `ramp` (0 at the bottom to 0.5 at the top), `flat` (0.05) or `peaks:V1,V2,...`
        (tents 5 % of the range wide), opacities per UNIT_DISTANCE (ParaView's scalar opacity unit distance;
        default: the mesh's average cell size), so tau = -ln(1 - o) / D. MESH: a vfray.Mesh or a TetMesh."""
        from . import presets

        tm = mesh.prepared() if hasattr(mesh, "prepared") else mesh
        color, ext = presets.preset(name, tm, range, opacity, unit_distance)
        return cls(color, ext)

    @classmethod
    def default(cls, mesh) -> TransferFunction:
        """The command line's default for MESH (a vfray.Mesh or a prepared TetMesh)."""
        return default_for(mesh.prepared() if hasattr(mesh, "prepared") else mesh)


def _one_sided(table: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values of the piecewise-linear TABLE (s, values...) at S from the left and from the right
    (they differ only where a control point is repeated: a step), clamped beyond the ends."""
    x, y = table[:, 0], table[:, 1:]
    lo = np.clip(np.searchsorted(x, s, side="left"), 0, len(x) - 1)      # first control point >= s
    hi = np.clip(np.searchsorted(x, s, side="right") - 1, 0, len(x) - 1)  # last control point <= s
    interp = np.stack([np.interp(s, x, y[:, k]) for k in range(y.shape[1])], axis=1)
    at = x[lo] == s
    left = np.where(at[:, None], y[lo], interp)
    right = np.where((x[hi] == s)[:, None], y[hi], interp)
    return left, right


def _table(data, key: str, width: int, where: str) -> np.ndarray:
    if key not in data:
        raise TransferFunctionError(f"transfer function has no '{key}' list", where)
    rows = data[key]
    if not isinstance(rows, list) or not rows:
        raise TransferFunctionError(f"'{key}' must be a non-empty list of [s, ...] entries", where)
    out = np.empty((len(rows), width))
    for i, row in enumerate(rows):
        if not isinstance(row, (list, tuple)) or len(row) != width:
            raise TransferFunctionError(f"'{key}' entry {i} must have {width} numbers, got {row!r}", where)
        try:
            vals = [float(x) for x in row]
        except (TypeError, ValueError):
            raise TransferFunctionError(f"'{key}' entry {i} is not numeric: {row!r}", where) from None
        if not all(math.isfinite(v) for v in vals) or any(isinstance(x, bool) for x in row):
            raise TransferFunctionError(f"'{key}' entry {i} is not finite: {row!r}", where)
        out[i] = vals
    if np.any(np.diff(out[:, 0]) < 0):
        i = int(np.flatnonzero(np.diff(out[:, 0]) < 0)[0]) + 1
        raise TransferFunctionError(f"'{key}' entry {i} is out of order (s must not decrease): {rows[i]!r}", where)
    return out


def from_dict(data, where: str = "transfer function") -> TransferFunction:
    if not isinstance(data, dict):
        raise TransferFunctionError("transfer function must be a JSON object with 'color' and 'extinction'", where)
    unknown = set(data) - {"color", "extinction", "comment", "name"}
    if unknown:
        raise TransferFunctionError(f"unknown transfer-function keys {sorted(unknown)}", where)
    color = _table(data, "color", 4, where)
    ext = _table(data, "extinction", 2, where)
    if np.any(ext[:, 1] < 0):
        i = int(np.flatnonzero(ext[:, 1] < 0)[0])
        raise TransferFunctionError(f"'extinction' entry {i} is negative: {data['extinction'][i]!r}", where)
    if np.any(color[:, 1:] < 0):
        i = int(np.flatnonzero(np.any(color[:, 1:] < 0, axis=1))[0])
        raise TransferFunctionError(f"'color' entry {i} has a negative component: {data['color'][i]!r}", where)
    # A repeated s is a step (left value, right value); breakpoints() keeps both sides.
    return TransferFunction(color, ext)


def load(path, mesh=None, *, range=None, unit_distance=None) -> TransferFunction:
    """A JSON file: vfray's {"color", "extinction"} as it is, or a ParaView preset (`FILE#NAME` picks one)
    over MESH with RANGE and UNIT_DISTANCE (TransferFunction.from_paraview); or the JSON itself, inline (a
    string that starts with `{`: what vfray.scene writes)."""
    from . import paraview

    if isinstance(path, str) and path.lstrip().startswith("{"):
        where, name = "--tf (inline JSON)", None
        try:
            data = json.loads(path)
        except json.JSONDecodeError as exc:
            raise TransferFunctionError(f"transfer function is not valid JSON: {exc.msg} at column {exc.colno}",
                                        where) from None
    else:
        data, where, name = paraview.read(path)
    if paraview.is_preset(data):
        return TransferFunction(*paraview.load(data, mesh, range=range, unit_distance=unit_distance, name=name,
                                               where=where))
    if name is not None or range is not None or unit_distance is not None:
        raise UsageError("--range, --unit-distance and #NAME are for ParaView presets; a vfray transfer function "
                         "holds tau and is used as it is", where)
    return from_dict(data, where)


def cool_warm_percentiles(scalar_range, length_scale: float, values=None) -> TransferFunction:
    """The command line's default until December 2026 (the study keeps its own copy: vfray.study.pinned), for tests that
    want a TF with a body and bright tails: cool-to-warm colour over the 1st-99th percentile of VALUES (the
    mesh's scalars; the range when not given), and an extinction that rises with the percentile
    rank, so the rare high values glow through a faint body; optical depth about 6 across the
    mesh (`length_scale`, e.g. its diagonal) at the top."""
    lo, hi = float(scalar_range[0]), float(scalar_range[1])
    if values is not None and np.size(values):
        q = np.percentile(np.asarray(values, dtype=np.float64), [1, 5, 25, 50, 75, 95, 99])
    else:
        q = lo + (hi - lo) * np.array([0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99])
    if not q[-1] > q[0]:
        q = q[0] + np.linspace(0.0, 1.0, len(q))
    q = np.maximum.accumulate(q)
    span = q[-1] - q[0]
    color = np.array([[q[0] + t * span, r, g, b] for t, r, g, b in COOL_TO_WARM])
    tau_max = 6.0 / max(length_scale, 1e-30)
    ext = np.column_stack([q, tau_max * np.array([0.0, 0.01, 0.03, 0.08, 0.2, 0.6, 1.0])])
    return TransferFunction(color, ext)


default = renamed("vfray.tf.default", "vfray.tf.cool_warm_percentiles", cool_warm_percentiles)


def default_for(mesh) -> TransferFunction:
    """The command line's default for a TetMesh: viridis over the scalar range (32 knots) and an opacity ramp
    from 0 at the bottom, in ParaView's unit distance (the cell size: vfray.presets.unit_distance), to the
    opacity that makes a ray through the mesh's mean chord absorb 90 % at the top (presets.default_top):
    neither opaque nor empty. For uniform density (`--scalar constant`), grey with optical depth 3 across
    the bounding-box diagonal."""
    from . import presets
    from .readers.base import CONSTANT

    if mesh.scalar_name == CONSTANT:
        tau = 3.0 / max(float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0])), 1e-30)
        return from_dict({"color": [[0.0, 0.9, 0.9, 0.9]], "extinction": [[0.0, tau]]})
    color, ext = presets.preset(presets.DEFAULT_CMAP, mesh, top=presets.default_top(mesh))
    return TransferFunction(color, ext)
