"""ParaView colour/opacity presets (its JSON preset format) as vfray colour and extinction tables.

A preset file holds a list of presets (or one): `Name`, `ColorSpace`, `RGBPoints` [x, r, g, b, ...] and,
optionally, `Points` [x, o, midpoint, sharpness, ...] (the scalar opacity function). `FILE#NAME` picks the
preset named NAME; without it, the first one is taken. What vfray has no use for is ignored (`NanColor`,
`Annotations`, `Creator`, `DefaultMap`, ...); categorical presets (`IndexedColors`, no `RGBPoints`) and
log-scale ones (`UseLogScale`) are refused.

Colour follows vtkColorTransferFunction::GetTable (midpoint 0.5, sharpness 0, as RGBPoints have none):
- `RGB`: the RGBPoints are the knots as they are; more than MAX_KNOTS of them are resampled (below).
- `HSV` (ParaView's default HSVWrap off, or the preset's `HSVWrap`), `Lab`, `Diverging` (Moreland's Msh)
  and `Lab/CIEDE2000` (sampled with VTK itself, which must be installed) are interpolated in their space,
  then resampled to at most MAX_KNOTS RGB knots.
- `Step`: piecewise constant, each node's colour on (x_prev, x]: every step is a repeated s, kept exactly
  (2n - 2 knots for n nodes, whatever n).
Opacity follows vtkPiecewiseFunction::GetTable (its midpoint/sharpness Hermite curve); each opacity o
becomes tau = -ln(1 - o) / D (D: the unit distance), o clamped to OPACITY_MAX. The curve tau(x) is what
vfray integrates linearly between knots, so it is resampled too (its nodes kept when there are few).
Without `Points`, the opacity is `--opacity ramp` over the RGBPoints' range.

Resampling: the curve is sampled densely; the knots are its ends, its steps, its nodes (when there are at
most MAX_KNOTS // 2) and the fewest samples more for the piecewise-linear curve through them to be within
the tolerance of every sample, or, where that takes more than MAX_KNOTS, the smallest error MAX_KNOTS allow.
A repeated x (here or in the preset) is a step: vfray's tables keep the values on both sides.
"""

from __future__ import annotations

import json
import math
import pathlib
import warnings

import numpy as np

from . import presets
from .errors import TransferFunctionError, UsageError
from .presets import MAX_KNOTS

OPACITY_MAX = 1.0 - 1e-12   # an opacity 1 is clamped here: tau = 27.6 / D (as presets.preset does)
COLOR_TOL = 1e-3            # resampled colour: max RGB error over the samples (or MAX_KNOTS knots)
OPACITY_TOL = 1e-3          # resampled opacity: max error in o = 1 - exp(-tau D) over the samples
SAMPLES = 2048              # dense samples of a curve, spread over its segments
SPACES = {"rgb": "RGB", "hsv": "HSV", "lab": "Lab", "diverging": "Diverging", "step": "Step",
          "lab/ciede2000": "Lab/CIEDE2000"}
KEYS = ("RGBPoints", "IndexedColors", "Points", "ColorSpace")   # any of these: a ParaView preset

# sRGB (D65) as vtkMath writes it: RGBToXYZ's and XYZToRGB's matrices, the white point of XYZToLab.
RGB2XYZ = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
XYZ2RGB = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])
WHITE = np.array([0.9505, 1.000, 1.089])


def is_preset(data) -> bool:
    """Whether parsed JSON DATA is a ParaView preset document (a list of objects, or an object with its keys)."""
    if isinstance(data, list):
        return bool(data) and all(isinstance(p, dict) for p in data)
    return isinstance(data, dict) and "color" not in data and "extinction" not in data and any(k in data for k in KEYS)


def split_name(path) -> tuple[pathlib.Path, str | None]:
    """(file, preset name) of PATH: `presets.json#Name` names a preset, unless a file of that whole name exists."""
    text = str(path)
    if "#" in text and not pathlib.Path(text).exists():
        file, name = text.rsplit("#", 1)
        return pathlib.Path(file), name
    return pathlib.Path(text), None


def read(path) -> tuple[object, str, str | None]:
    """(parsed JSON, the file's name for messages, preset name or None) of PATH (`FILE` or `FILE#NAME`)."""
    file, name = split_name(path)
    try:
        text = file.read_text()
    except OSError as exc:
        raise TransferFunctionError(f"cannot read transfer function: {exc.strerror}", str(file)) from None
    try:
        return json.loads(text), str(file), name
    except json.JSONDecodeError as exc:
        raise TransferFunctionError(
            f"transfer function is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}", str(file)
        ) from None


def choose(doc, where: str, name: str | None = None) -> dict:
    """The preset NAME of DOC (a list of presets or one; exact name, else the only case-insensitive match),
    or its first one."""
    presets = doc if isinstance(doc, list) else [doc]
    if not presets:
        raise TransferFunctionError("ParaView preset file holds no presets", where)
    for i, p in enumerate(presets):
        if not isinstance(p, dict):
            raise TransferFunctionError(f"ParaView preset {i} is not a JSON object", where)
    if name is None:
        return presets[0]
    names = [p.get("Name") for p in presets]
    found = [p for p, n in zip(presets, names) if n == name]
    found = found or [p for p, n in zip(presets, names) if isinstance(n, str) and n.lower() == name.lower()]
    if len(found) != 1:
        listed = [repr(n) for n in names if isinstance(n, str)]
        more = f", ... ({len(listed)} in all)" if len(listed) > 12 else ""
        what = "no" if not found else f"{len(found)} presets match, need one"
        raise TransferFunctionError(f"{what} ParaView preset named {name!r}; the file has "
                                    f"{', '.join(listed[:12]) or 'no named presets'}{more}", where)
    return found[0]


def _flat(preset: dict, key: str, width: int, where: str) -> np.ndarray:
    """PRESET[KEY], a flat list of numbers, as (n, WIDTH) rows."""
    vals = preset[key]
    if not isinstance(vals, list) or not vals:
        raise TransferFunctionError(f"'{key}' must be a non-empty list of numbers", where)
    if len(vals) % width:
        raise TransferFunctionError(f"'{key}' has {len(vals)} numbers, not a multiple of {width}", where)
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in vals):
        bad = next(v for v in vals if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v))
        raise TransferFunctionError(f"'{key}' holds {bad!r}, not a finite number", where)
    rows = np.asarray(vals, dtype=np.float64).reshape(-1, width)
    return rows[np.argsort(rows[:, 0], kind="stable")]   # VTK sorts its nodes, keeping equal x in order


def _unit(rows: np.ndarray, cols, key: str, what: str, where: str) -> None:
    bad = np.flatnonzero(np.any((rows[:, cols] < 0) | (rows[:, cols] > 1), axis=1))
    if len(bad):
        raise TransferFunctionError(f"'{key}' point {int(bad[0])} has {what} outside [0, 1]: "
                                    f"{rows[bad[0]].tolist()}", where)


# ---------------------------------------------------------------------------------------------------------------
# colour spaces, vectorised over (n, 3) rows exactly as vtkMath and vtkColorTransferFunction compute them
# ---------------------------------------------------------------------------------------------------------------

def rgb_to_lab(rgb: np.ndarray) -> np.ndarray:
    """vtkMath::RGBToLab: sRGB gamma, D65 XYZ, CIELAB."""
    lin = np.where(rgb > 0.04045, ((np.maximum(rgb, 0.04045) + 0.055) / 1.055) ** 2.4, rgb / 12.92)
    v = (lin @ RGB2XYZ.T) / WHITE
    f = np.where(v > 0.008856, np.cbrt(v), 7.787 * v + 16.0 / 116.0)
    return np.stack([116 * f[:, 1] - 16, 500 * (f[:, 0] - f[:, 1]), 200 * (f[:, 1] - f[:, 2])], axis=1)


def lab_to_rgb(lab: np.ndarray) -> np.ndarray:
    """vtkMath::LabToRGB, with XYZToRGB's clipping (scaled down by the largest component above 1, then >= 0)."""
    fy = (lab[:, 0] + 16) / 116
    f = np.stack([lab[:, 1] / 500 + fy, fy, fy - lab[:, 2] / 200], axis=1)
    xyz = np.where(f ** 3 > 0.008856, f ** 3, (f - 16.0 / 116.0) / 7.787) * WHITE
    lin = xyz @ XYZ2RGB.T
    c = np.where(lin > 0.0031308, 1.055 * np.maximum(lin, 0.0031308) ** (1 / 2.4) - 0.055, 12.92 * lin)
    top = c.max(axis=1, keepdims=True)
    return np.maximum(np.where(top > 1.0, c / np.where(top > 1.0, top, 1.0), c), 0.0)


def rgb_to_hsv(rgb: np.ndarray) -> np.ndarray:
    """vtkMath::RGBToHSV (hue in [0, 1))."""
    r, g, b = rgb.T
    cmax, cmin = rgb.max(axis=1), rgb.min(axis=1)
    s = np.where(cmax > 0, (cmax - cmin) / np.where(cmax > 0, cmax, 1.0), 0.0)
    d = np.where(cmax > cmin, cmax - cmin, 1.0)
    h = np.where(r == cmax, (g - b) / 6 / d, np.where(g == cmax, 1 / 3 + (b - r) / 6 / d, 2 / 3 + (r - g) / 6 / d))
    h = np.where(h < 0, h + 1, h)
    return np.stack([np.where(s > 0, h, 0.0), s, cmax], axis=1)


def hsv_to_rgb(hsv: np.ndarray) -> np.ndarray:
    """vtkMath::HSVToRGB: the hue's sextant (its boundaries as VTK puts them), then saturation and value."""
    h, s, v = hsv.T
    one, zero = np.ones_like(h), np.zeros_like(h)
    conds = [(h > 1 / 6) & (h <= 1 / 3), (h > 1 / 3) & (h <= 0.5), (h > 0.5) & (h <= 2 / 3),
             (h > 2 / 3) & (h <= 5 / 6), (h > 5 / 6) & (h <= 1.0)]
    r = np.select(conds, [(1 / 3 - h) * 6, zero, zero, (h - 2 / 3) * 6, one], one)
    g = np.select(conds, [one, one, (2 / 3 - h) * 6, zero, zero], h * 6)
    b = np.select(conds, [zero, (h - 1 / 3) * 6, one, one, (1.0 - h) * 6], zero)
    return np.stack([(s * c + (1 - s)) * v for c in (r, g, b)], axis=1)


def _angle_diff(a1, a2):
    """vtkColorTransferFunctionSignedAngleDiff, quirk included (a positive difference past pi is 2 pi - d)."""
    d = a1 - a2
    pos = np.fmod(np.where(d >= 0, d, 0.0), 2 * np.pi)
    pos = np.where(pos > np.pi, 2 * np.pi - pos, pos)
    neg = np.fmod(np.where(d < 0, d, 0.0), 2 * np.pi)
    neg = np.where(neg < -np.pi, neg + 2 * np.pi, neg)
    return np.where(d >= 0, pos, neg)


def _msh(lab):
    m = np.sqrt((lab ** 2).sum(axis=1))
    s = np.where(m > 0.001, np.arccos(np.clip(lab[:, 0] / np.where(m > 0, m, 1.0), -1, 1)), 0.0)
    return m, s, np.where(s > 0.001, np.arctan2(lab[:, 2], lab[:, 1]), 0.0)


def _adjust_hue(m, s, h, unsat_m):
    """vtkColorTransferFunctionAdjustHue: a hue for an unsaturated end, spun for near-constant perceptual change."""
    with np.errstate(divide="ignore", invalid="ignore"):
        spin = s * np.sqrt(np.maximum(unsat_m ** 2 - m ** 2, 0.0)) / (m * np.sin(s))
    return np.where(m >= unsat_m - 0.1, h, np.where(h > -0.3 * np.pi, h + spin, h - spin))


def diverging(u, rgb1, rgb2) -> np.ndarray:
    """vtkColorTransferFunctionInterpolateDiverging (Moreland 2009): Msh interpolation, white between two
    distinct saturated ends."""
    m1, s1, h1 = _msh(rgb_to_lab(rgb1))
    m2, s2, h2 = _msh(rgb_to_lab(rgb2))
    white = (s1 > 0.05) & (s2 > 0.05) & (np.abs(_angle_diff(h1, h2)) > 0.33 * np.pi)
    mmid = np.maximum(np.maximum(m1, m2), 88.0)
    low, high = white & (u < 0.5), white & (u >= 0.5)
    m2, s2, h2 = np.where(low, mmid, m2), np.where(low, 0.0, s2), np.where(low, 0.0, h2)
    m1, s1, h1 = np.where(high, mmid, m1), np.where(high, 0.0, s1), np.where(high, 0.0, h1)
    u = np.where(low, 2 * u, np.where(high, 2 * u - 1, u))
    fix1, fix2 = (s1 < 0.05) & (s2 > 0.05), (s2 < 0.05) & (s1 > 0.05)
    h1, h2 = (np.where(fix1, _adjust_hue(m2, s2, h2, m1), h1),
              np.where(~fix1 & fix2, _adjust_hue(m1, s1, h1, m2), h2))
    m, s = (1 - u) * m1 + u * m2, (1 - u) * s1 + u * s2
    h = h1 + u * _angle_diff(h2, h1)
    return lab_to_rgb(np.stack([m * np.cos(s), m * np.sin(s) * np.cos(h), m * np.sin(s) * np.sin(h)], axis=1))


def interpolate(space: str, u, rgb1, rgb2, hsv_wrap: bool = False) -> np.ndarray:
    """(n, 3) colours a fraction U of the way from RGB1 to RGB2 (rows) in SPACE, as vtkColorTransferFunction."""
    u = np.asarray(u, dtype=np.float64)
    if space == "RGB":
        return (1 - u)[:, None] * rgb1 + u[:, None] * rgb2
    if space == "Lab":
        return lab_to_rgb((1 - u)[:, None] * rgb_to_lab(rgb1) + u[:, None] * rgb_to_lab(rgb2))
    if space == "Diverging":
        return diverging(u, rgb1, rgb2)
    if space == "HSV":
        a, b = rgb_to_hsv(rgb1), rgb_to_hsv(rgb2)
        if hsv_wrap:   # the shorter way round the hue circle
            wrap, first = np.abs(a[:, 0] - b[:, 0]) > 0.5, a[:, 0] > b[:, 0]
            a[:, 0] -= np.where(wrap & first, 1.0, 0.0)
            b[:, 0] -= np.where(wrap & ~first, 1.0, 0.0)
        hsv = (1 - u)[:, None] * a + u[:, None] * b
        hsv[:, 0] = np.where(hsv[:, 0] < 0, hsv[:, 0] + 1, hsv[:, 0])
        return hsv_to_rgb(hsv)
    if space == "Lab/CIEDE2000":
        return _ciede2000(u, rgb1, rgb2)
    raise ValueError(space)


def _ciede2000(u, rgb1, rgb2) -> np.ndarray:
    """VTK's own Lab/CIEDE2000 path (a shortest path in CIEDE2000 distance), per distinct pair of ends."""
    try:
        from vtkmodules.vtkRenderingCore import vtkColorTransferFunction
    except ImportError:
        raise TransferFunctionError("ColorSpace 'Lab/CIEDE2000' needs VTK (pip install vfray[vtk])") from None
    out = np.empty((len(u), 3))
    grid = np.linspace(0.0, 1.0, 1025)
    pairs, inverse = np.unique(np.concatenate([rgb1, rgb2], axis=1), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    for k, pair in enumerate(pairs):   # one VTK function per segment of the preset, sampled on a fine grid
        ctf = vtkColorTransferFunction()
        ctf.SetColorSpaceToLabCIEDE2000()
        ctf.AddRGBPoint(0.0, *pair[:3])
        ctf.AddRGBPoint(1.0, *pair[3:])
        table = np.empty(3 * len(grid))
        ctf.GetTable(0.0, 1.0, len(grid), table)   # VTK's path colours are whole 1/255 steps: interp adds little
        at = inverse == k
        out[at] = np.stack([np.interp(u[at], grid, c) for c in table.reshape(-1, 3).T], axis=1)
    return out


# ---------------------------------------------------------------------------------------------------------------
# opacity: vtkPiecewiseFunction's curve between two nodes
# ---------------------------------------------------------------------------------------------------------------

def piecewise(u, y1, y2, midpoint, sharpness) -> np.ndarray:
    """vtkPiecewiseFunction::GetTable between nodes (Y1, MIDPOINT, SHARPNESS) and Y2 at fraction U: the
    midpoint's linear remap, then linear (sharpness < 0.01) or the sharpened Hermite curve clamped to [y1, y2]
    (VTK's `sharpness > 0.99` constant falls through to that curve too, so it is not special here)."""
    mid = np.clip(midpoint, 1e-5, 1 - 1e-5)
    s = np.where(u < mid, 0.5 * u / mid, 0.5 + 0.5 * (u - mid) / (1.0 - mid))
    p = 1.0 + 10 * sharpness
    sh = np.where(s < 0.5, 0.5 * (2 * np.minimum(s, 0.5)) ** p,
                  np.where(s > 0.5, 1.0 - 0.5 * (2 * (1.0 - np.maximum(s, 0.5))) ** p, s))
    ss, sss = sh * sh, sh * sh * sh
    t = (1.0 - sharpness) * (y2 - y1)
    herm = (2 * sss - 3 * ss + 1) * y1 + (-2 * sss + 3 * ss) * y2 + (sss - 2 * ss + sh) * t + (sss - ss) * t
    herm = np.clip(herm, np.minimum(y1, y2), np.maximum(y1, y2))
    return np.where(sharpness < 0.01, (1 - s) * y1 + s * y2, herm)


# ---------------------------------------------------------------------------------------------------------------
# sampling and resampling
# ---------------------------------------------------------------------------------------------------------------

def _samples(x: np.ndarray, ends, curve, per_segment: int | None = None):
    """Dense samples (xs, ys, forced) of a curve through nodes X: (x[0], ENDS[0]) then, on each segment of
    positive width, CURVE(u, segment indices) at fractions u in [0, 1] (all nodes at one x: ENDS, the first
    and the last node's values). Where a segment's end and the next one's start differ (a repeated x or a
    jump), both are kept and forced; where they agree, one is."""
    segs = np.flatnonzero(np.diff(x) > 0)
    m = per_segment or max(2, min(512, 2 * (SAMPLES // max(len(segs), 1) // 2)))   # even: u = 0.5 is a sample
    u = np.tile(np.linspace(0.0, 1.0, m + 1), len(segs))
    j = np.repeat(segs, m + 1)
    ends = np.asarray(ends, dtype=np.float64)
    if len(segs):
        xs = np.concatenate([x[:1], x[j] + u * (x[j + 1] - x[j])])
        ys = np.concatenate([ends[:1], curve(u, j)])
    else:
        xs, ys = x[[0, -1]], ends
    # one sample per junction where both sides agree; a step otherwise
    same_x = np.concatenate([[False], xs[1:] == xs[:-1]])
    jump = same_x & np.any(np.abs(ys - np.roll(ys, 1, axis=0)) > 1e-12, axis=1)
    drop = same_x & ~jump
    forced = np.zeros(len(xs), dtype=bool)
    forced[[0, -1]] = True
    forced |= jump | np.roll(jump, -1)
    keep = ~drop
    return xs[keep], ys[keep], forced[keep]


def _chord_error(xs, ys, i: int, j: int, error) -> float:
    """The largest ERROR of the chord from sample I to sample J over the samples between them."""
    x, y = xs[i:j + 1], ys[i:j + 1]
    t = (x - x[0]) / (x[-1] - x[0]) if x[-1] > x[0] else np.zeros(len(x))
    return float(error(y[0] + t[:, None] * (y[-1] - y[0]), y).max())


def _cover(xs, ys, forced, eps: float, error, limit: int) -> np.ndarray:
    """Knot mask: FORCED, then from each knot the farthest sample whose chord stays within EPS (a doubling, then a
    bisecting search), so the fewest knots for EPS; it stops once past LIMIT knots."""
    keep = forced.copy()
    ends = np.flatnonzero(forced)
    for a, b in zip(ends[:-1], ends[1:]):   # the pieces between forced knots (steps, nodes)
        i = a
        while _chord_error(xs, ys, i, b, error) > eps:
            ok, step = i + 1, 1   # two neighbouring samples: a chord with no error
            while ok + step < b and _chord_error(xs, ys, i, ok + step, error) <= eps:
                ok, step = ok + step, 2 * step
            bad = min(ok + step, b)
            while bad - ok > 1:
                mid = (ok + bad) // 2
                ok, bad = (mid, bad) if _chord_error(xs, ys, i, mid, error) <= eps else (ok, mid)
            keep[ok], i = True, ok
            if keep.sum() > limit:
                return keep
    return keep


def fit(xs: np.ndarray, ys: np.ndarray, forced: np.ndarray, tol: float, error=None) -> np.ndarray:
    """Mask of the knots among samples (XS, YS): FORCED (first and last included) and the fewest more for the
    piecewise-linear curve through them to be within TOL of every sample (ERROR(approx, ys) per sample; the
    largest absolute difference by default); when that takes more than MAX_KNOTS, the smallest error that
    MAX_KNOTS allow (a bisection on it). A repeated x is walked in sample order: the samples between two knots
    are those between their indices."""
    error = error or (lambda a, y: np.abs(a - y).max(axis=1))
    keep = _cover(xs, ys, forced, tol, error, MAX_KNOTS)
    if keep.sum() <= MAX_KNOTS or forced.sum() >= MAX_KNOTS:
        return keep if keep.sum() <= MAX_KNOTS else forced
    ends = np.flatnonzero(forced)
    lo = tol
    hi = max(_chord_error(xs, ys, a, b, error) for a, b in zip(ends[:-1], ends[1:]))   # forced knots alone
    for _ in range(24):   # the error MAX_KNOTS reach, to about 3 %
        if hi <= 1.03 * lo:
            break
        mid = math.sqrt(lo * hi) if lo > 0 else 0.5 * hi
        lo, hi = (lo, mid) if _cover(xs, ys, forced, mid, error, MAX_KNOTS).sum() <= MAX_KNOTS else (mid, hi)
    return _cover(xs, ys, forced, hi, error, MAX_KNOTS)


def _trim(rows: np.ndarray) -> np.ndarray:
    """ROWS without the middle ones of three or more at one s (a step keeps only its two sides)."""
    s = rows[:, 0]
    inner = np.concatenate([[False], (s[1:-1] == s[:-2]) & (s[1:-1] == s[2:]), [False]]) if len(s) > 2 else \
        np.zeros(len(s), dtype=bool)
    return rows[~inner]


def color_knots(rgb_points: np.ndarray, space: str, hsv_wrap: bool = False) -> np.ndarray:
    """(k, 4) rows (s, r, g, b) of RGBPoints rows (x, r, g, b) interpolated in SPACE (see the module's doc)."""
    x, rgb = rgb_points[:, 0], rgb_points[:, 1:]
    if space == "RGB" and len(x) <= MAX_KNOTS:
        return _trim(rgb_points)
    if space == "Step":   # VTK: the colour of the node to the right on (x_prev, x]; the first node's at x[0]
        pairs = np.stack([np.column_stack([x[:-1], rgb[1:]]), np.column_stack([x[1:], rgb[1:]])], axis=1)
        rows = np.concatenate([rgb_points[:1], pairs.reshape(-1, 4)])
        dup = np.concatenate([[False], np.all(rows[1:] == rows[:-1], axis=1)])
        return _trim(rows[~dup])
    xs, ys, forced = _samples(x, rgb[[0, -1]], lambda u, j: interpolate(space, u, rgb[j], rgb[j + 1], hsv_wrap),
                              per_segment=1 if space == "RGB" else None)
    if len(x) <= MAX_KNOTS // 2:
        forced |= np.isin(xs, x)
    keep = fit(xs, ys, forced, COLOR_TOL)
    return _trim(np.column_stack([xs[keep], ys[keep]]))


def opacity_knots(points: np.ndarray) -> np.ndarray:
    """(k, 2) rows (s, -ln(1 - o)) (tau times the unit distance) of Points rows (x, o, midpoint, sharpness)."""
    x, o, mid, sharp = points.T

    def depth(op):
        return -np.log1p(-np.minimum(op, OPACITY_MAX))

    xs, ys, forced = _samples(x, depth(o[[0, -1]])[:, None],
                              lambda u, j: depth(piecewise(u, o[j], o[j + 1], mid[j], sharp[j]))[:, None])
    if len(x) <= MAX_KNOTS // 2:
        forced |= np.isin(xs, x)
    keep = fit(xs, ys, forced, OPACITY_TOL, error=lambda a, y: np.abs(np.exp(-a) - np.exp(-y)).max(axis=1))
    return _trim(np.column_stack([xs[keep], ys[keep]]))


# ---------------------------------------------------------------------------------------------------------------
# a preset as tables
# ---------------------------------------------------------------------------------------------------------------

def tables(preset: dict, where: str, mesh=None, range=None, unit_distance=None):
    """(colour rows (s, r, g, b), extinction rows (s, tau)) of one ParaView PRESET (a dict). RANGE (LO, HI):
    the preset's x values mapped linearly from the RGBPoints' range onto it (Points with the same map);
    otherwise they are used as they are, with a warning when they miss MESH's scalar range. UNIT_DISTANCE:
    the opacities' D (default: presets.unit_distance(MESH)); a preset needs one or the other."""
    name = preset.get("Name")
    where = f"{where}#{name}" if isinstance(name, str) else where
    if preset.get("IndexedColors") and "RGBPoints" not in preset:
        raise TransferFunctionError("categorical ParaView preset (IndexedColors): vfray maps a continuous scalar, "
                                    "it needs RGBPoints", where)
    if "RGBPoints" not in preset:
        raise TransferFunctionError("ParaView preset has no 'RGBPoints'", where)
    if preset.get("UseLogScale"):
        raise TransferFunctionError("log-scale ParaView presets (UseLogScale) are not supported", where)
    raw_space = preset.get("ColorSpace", "RGB")
    space = SPACES.get(str(raw_space).lower())
    if space is None:
        raise TransferFunctionError(f"unknown ColorSpace {raw_space!r} (known: {', '.join(SPACES.values())})", where)
    rgb = _flat(preset, "RGBPoints", 4, where)
    _unit(rgb, [1, 2, 3], "RGBPoints", "a colour component", where)
    pts = _flat(preset, "Points", 4, where) if "Points" in preset else None
    if pts is not None:
        for col, what in ((1, "an opacity"), (2, "a midpoint"), (3, "a sharpness")):
            _unit(pts, [col], "Points", what, where)

    tm = mesh.prepared() if hasattr(mesh, "prepared") else mesh
    if unit_distance is None and tm is None:
        raise UsageError("a ParaView preset's opacities need a unit distance: give the mesh or unit_distance", where)
    d = presets.unit_distance(tm) if unit_distance is None else float(unit_distance)
    if not d > 0:
        raise UsageError(f"--unit-distance must be positive, not {unit_distance}")

    a, b = float(rgb[0, 0]), float(rgb[-1, 0])
    if range is not None:
        lo, hi = (float(v) for v in range)
        if not hi > lo:
            raise UsageError(f"--range must have LO < HI, not {lo:g} {hi:g}")
        # ParaView's "rescale to custom range": x -> lo + (x - a) (hi - lo) / (b - a)
        scale = (hi - lo) / (b - a) if b > a else 0.0
        mid = lo if b > a else 0.5 * (lo + hi)
        rgb[:, 0] = mid + (rgb[:, 0] - a) * scale
        if pts is not None:
            pts[:, 0] = mid + (pts[:, 0] - a) * scale
    elif tm is not None and getattr(tm, "scalar_range", None) is not None:
        lo, hi = (float(v) for v in tm.scalar_range)
        if b < lo or a > hi:
            warnings.warn(f"ParaView preset {where} spans [{a:g}, {b:g}], which misses the scalar range "
                          f"[{lo:g}, {hi:g}]: map it onto the data with --range LO HI (the API's range=)", UserWarning,
                          stacklevel=2)

    color = color_knots(rgb, space, bool(preset.get("HSVWrap", False)))
    if pts is None:   # vfray's --opacity ramp over the colours' range
        lo, hi = float(rgb[0, 0]), float(rgb[-1, 0])
        lo, hi = (lo, hi) if hi > lo else (lo - 0.5, hi + 0.5)
        op = presets.opacity_points("ramp", lo, hi)
        depth = np.column_stack([op[:, 0], -np.log1p(-np.minimum(op[:, 1], OPACITY_MAX))])
    else:
        depth = opacity_knots(pts)
    return color, np.column_stack([depth[:, 0], depth[:, 1] / d])


def load(source, mesh=None, *, range=None, unit_distance=None, name=None, where=None):
    """(colour rows, extinction rows) of a ParaView preset: SOURCE a path (`FILE` or `FILE#NAME`) or the parsed
    document (a list of presets or one, from the file WHERE); NAME picks a preset too. See tables() for the rest."""
    if isinstance(source, (list, dict)):
        doc, picked = source, None
        where = where or "ParaView preset"
    else:
        doc, where, picked = read(source)
    preset = choose(doc, where, name if name is not None else picked)
    return tables(preset, where, mesh, range=range, unit_distance=unit_distance)
