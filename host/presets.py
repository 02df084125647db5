"""Transfer-function presets: a matplotlib colormap over a scalar range and an opacity mode, in ParaView's
terms (TransferFunction.preset, `--cmap`, `--range`, `--opacity`, `--unit-distance`).

Opacity o is what a slab one *unit distance* D thick absorbs (ParaView's "scalar opacity unit distance"), so
the extinction the kernels integrate is tau = -ln(1 - o) / D. A preset's colour has at most MAX_KNOTS
breakpoints: every breakpoint splits the segments that cross it, which costs traversal time."""

from __future__ import annotations

import re

import numpy as np

from .errors import UsageError

MAX_KNOTS = 32          # colour breakpoints of a preset (the colormap sampled evenly over the range)
DEFAULT_CMAP = "viridis"   # the default TF's colormap: perceptually uniform
DEFAULT_ALPHA = 0.9     # the default TF's opacity through the mesh's mean chord at the top of the range
MAX_TOP = 0.999         # the most opacity the default's ramp may reach per unit distance
RAMP_TOP = 0.5          # opacity at the top of the range with --opacity ramp (0 at the bottom)
FLAT = 0.05             # opacity everywhere with --opacity flat
PEAK = 0.5              # opacity at each value of --opacity peaks
PEAK_WIDTH = 0.05       # a peak's tent: this fraction of the range wide, centred on its value


def unit_distance(mesh) -> float:
    """ParaView's default scalar opacity unit distance for MESH (a prepared TetMesh): the average cell's
    size, the bounding box's diagonal over the cube root of the number of cells."""
    diag = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    return max(diag / max(len(mesh.tets), 1) ** (1.0 / 3.0), 1e-30)


def mean_chord(mesh) -> float:
    """The mean length of MESH's rays in its default ('auto') view: its volume over its orthographic
    silhouette's area (Cauchy: every ray through the silhouette, entries to exits)."""
    from . import views
    from .mesh import signed_volumes6

    six = signed_volumes6(np.asarray(mesh.positions, np.float64), mesh.tets)   # a chunk of tets at a time
    volume = float(np.abs(six).sum()) / 6
    tris = views.boundary_triangles(mesh)
    cell = 2 * views._radius(mesh.bounds)[1] / views.SILHOUETTE_GRID
    area = views.silhouette_area(tris, *views.VIEWS[views.auto_view(mesh)], cell)
    return volume / area if area > 0 else float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))


def default_top(mesh, d: float | None = None) -> float:
    """The default ramp's opacity per unit distance D at the top of the range: the one that makes a ray
    through the mean chord there absorb DEFAULT_ALPHA, 1 - (1 - alpha)^(D / chord). Neither opaque nor
    empty whatever the mesh's depth in cells (the SLAC pillbox is an eighth of a cell deep on average, Blunt
    Fin twelve cells)."""
    d = unit_distance(mesh) if d is None else d
    return float(min(1.0 - (1.0 - DEFAULT_ALPHA) ** (d / max(mean_chord(mesh), 1e-300)), MAX_TOP))


def colormap_knots(name: str, lo: float, hi: float, n: int = MAX_KNOTS) -> np.ndarray:
    """(n, 4) rows (s, r, g, b): matplotlib's colormap NAME sampled at n evenly spaced points of [lo, hi]."""
    import matplotlib

    try:
        cmap = matplotlib.colormaps[name]
    except KeyError:
        some = ", ".join(sorted(k for k in matplotlib.colormaps if not k.endswith("_r"))[:12])
        raise UsageError(f"unknown colormap '{name}'", f"matplotlib's names, e.g. {some}, ...") from None
    u = np.linspace(0.0, 1.0, n)
    rgb = np.asarray(cmap(u))[:, :3]
    return np.column_stack([lo + u * (hi - lo), rgb])


def opacity_points(mode: str, lo: float, hi: float, top: float = RAMP_TOP) -> np.ndarray:
    """(k, 2) rows (s, o) of an opacity mode over [lo, hi]: `ramp` (0 to TOP), `flat` or `peaks:V1,V2,...`."""
    span = hi - lo
    if mode == "ramp":
        return np.array([[lo, 0.0], [hi, top]])
    if mode == "flat":
        return np.array([[lo, FLAT], [hi, FLAT]])
    m = re.fullmatch(r"peaks:(.+)", mode)
    if not m:
        raise UsageError("--opacity must be ramp, flat or peaks:V1,V2,...", mode)
    try:
        values = sorted(float(v) for v in m.group(1).split(","))
    except ValueError:
        raise UsageError("--opacity peaks: takes comma-separated numbers", mode) from None
    half = 0.5 * PEAK_WIDTH * span
    rows = [[lo, 0.0]]
    for v in values:
        if not lo - half <= v <= hi + half:
            raise UsageError(f"--opacity peak {v:g} lies outside the range [{lo:g}, {hi:g}]", mode)
        rows += [[v - half, 0.0], [v, PEAK], [v + half, 0.0]]
    rows.append([hi, 0.0])
    if np.any(np.diff(values) < 2 * half):
        raise UsageError("--opacity peaks overlap (each is 5 % of the range wide)", mode)
    pts = np.array(rows)
    return pts[np.argsort(pts[:, 0], kind="stable")]


def preset(name: str, mesh, range=None, opacity: str = "ramp", unit_distance_: float | None = None,
           top: float = RAMP_TOP):
    """(colour rows (s, r, g, b), extinction rows (s, tau)) of colormap NAME over RANGE (default: the mesh's
    scalar range) with OPACITY (a ramp to TOP), in opacity per UNIT_DISTANCE_ (default: unit_distance(mesh))."""
    lo, hi = (float(x) for x in (mesh.scalar_range if range is None else range))
    if not hi > lo:
        if range is not None:
            raise UsageError(f"--range must have LO < HI, not {lo:g} {hi:g}")
        lo, hi = lo - 0.5, hi + 0.5   # a constant field: a range around its value
    d = unit_distance(mesh) if unit_distance_ is None else float(unit_distance_)
    if not d > 0:
        raise UsageError(f"--unit-distance must be positive, not {unit_distance_}")
    op = opacity_points(opacity, lo, hi, top)
    tau = -np.log1p(-np.clip(op[:, 1], 0.0, 1.0 - 1e-12)) / d
    return colormap_knots(name, lo, hi), np.column_stack([op[:, 0], tau])
