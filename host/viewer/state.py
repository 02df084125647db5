"""The viewer's state as one plain value: the mesh's source and array, the camera and its verbs (orbit, pan,
zoom, named views, reset), the colour and opacity nodes the page edits, the render options; every value the
page sends is checked here (clamped, or refused with a ViewError whose message the page shows), and the state
turns into the TransferFunction it renders and the `vfray render` line that reproduces the frame bitwise."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import presets, scene, views
from ..camera import Camera
from ..errors import UsageError
from ..options import RenderOptions
from ..tf import TransferFunction

VIEW_NAMES = (views.DEFAULT, *views.VIEWS)   # the named views the page offers
MIN_SIZE, MAX_SIZE = 16, 4096      # a frame's width and height (pixels)
MAX_ZOOM = 1000.0                  # magnification either way, against the home view
MAX_NODES = 256                    # colour or opacity nodes from the page
MAX_OPACITY = 0.999                # per unit distance: 1 would be an infinite extinction
ORBIT_DEG_PER_FRAME = 180.0        # a drag across the frame's height turns the eye this far
CMAPS = ("viridis", "plasma", "inferno", "magma", "cividis", "turbo", "coolwarm", "jet", "gray", "Blues",
         "ParaView: Cool to Warm", "ParaView: Rainbow Uniform", "ParaView: Black-Body Radiation")
# ParaView's presets the page offers beside matplotlib's (knots as ParaView's own, r g b in [0, 1])
PARAVIEW_CMAPS = {
    "ParaView: Cool to Warm": [(0.0, 0.23, 0.299, 0.754), (0.5, 0.865, 0.865, 0.865), (1.0, 0.706, 0.016, 0.150)],
    "ParaView: Rainbow Uniform": [(0.0, 0.02, 0.381, 0.998), (0.2, 0.02, 0.811, 0.996), (0.4, 0.12, 0.937, 0.44),
                                  (0.6, 0.8, 0.961, 0.003), (0.8, 0.998, 0.591, 0.02), (1.0, 0.958, 0.084, 0.019)],
    "ParaView: Black-Body Radiation": [(0.0, 0.0, 0.0, 0.0), (0.39, 0.9, 0.0, 0.0), (0.58, 0.9, 0.9, 0.0),
                                       (1.0, 1.0, 1.0, 1.0)],
}


class ViewError(UsageError):
    """A value from the page refused: its message is shown on the page, the state stays as it was."""


def _finite(x, what: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ViewError(f"{what} must be a number, not {x!r}") from None
    if not math.isfinite(v):
        raise ViewError(f"{what} must be finite, not {x!r}")
    return v


def colormap_nodes(name: str, lo: float, hi: float) -> np.ndarray:
    """(n, 4) colour nodes (s, r, g, b) of colormap NAME (matplotlib's, or one of PARAVIEW_CMAPS) over [lo, hi]."""
    if name in PARAVIEW_CMAPS:
        k = np.asarray(PARAVIEW_CMAPS[name], np.float64)
        return np.column_stack([lo + k[:, 0] * (hi - lo), k[:, 1:]])
    return presets.colormap_knots(name, lo, hi, 16)   # 16 knots: few handles to drag, few breakpoints


@dataclasses.dataclass
class ViewState:
    """What the page shows. SOURCE names the mesh and its array; CAMERA the current view and HOME the one
    "reset" goes back to; COLOR (s, r, g, b) and OPACITY (s, o) the editor's nodes in data units, opacities
    per UNIT_DISTANCE; RANGE the array's (lo, hi); ARRAYS the names the array menu offers; OPTIONS the
    render options (scheduler, precision, walls...)."""

    source: scene.MeshSource
    camera: Camera
    home: Camera
    color: np.ndarray
    opacity: np.ndarray
    unit_distance: float
    range: tuple
    arrays: tuple = ()
    time_steps: int = 0   # the file's time steps (Exodus II), 0: none
    cmap: str = presets.DEFAULT_CMAP
    options: RenderOptions = dataclasses.field(default_factory=lambda: RenderOptions.of("ray"))
    version: int = 0   # bumped by every change: the frame source renders the newest

    @classmethod
    def for_mesh(cls, source: scene.MeshSource, tet, *, width: int = 512, height: int = 512, arrays=(),
                 options: RenderOptions | None = None, camera: Camera | None = None, time_steps: int = 0
                 ) -> ViewState:
        """The first view of TET (the prepared mesh SOURCE reads): the 'auto' view (or CAMERA), viridis over
        the array's range with the default opacity ramp (vfray.presets.default_top)."""
        cam = camera or Camera.view(tet, "auto", clamp_size(width), clamp_size(height))
        lo, hi = _range(tet)
        d = presets.unit_distance(tet)
        top = presets.default_top(tet, d)
        return cls(source=source, camera=cam, home=cam, color=colormap_nodes(presets.DEFAULT_CMAP, lo, hi),
                   opacity=np.array([[lo, 0.0], [hi, top]]), unit_distance=d, range=(lo, hi),
                   arrays=tuple(arrays), options=options or RenderOptions.of("ray"), time_steps=int(time_steps))

    def changed(self) -> ViewState:
        self.version += 1
        return self

    # -- camera verbs ----------------------------------------------------------------------------------
    def orbit(self, dx: float, dy: float) -> ViewState:
        """Turn the eye about the centre for a drag of (DX, DY) pixels (right, up)."""
        per_px = ORBIT_DEG_PER_FRAME / self.camera.height
        dx, dy = _finite(dx, "drag"), _finite(dy, "drag")
        self.camera = self.camera.azimuth(-dx * per_px).elevation(-dy * per_px)
        return self.changed()

    def pan(self, dx: float, dy: float) -> ViewState:
        """Move eye and centre across the view so that the scene follows a drag of (DX, DY) pixels."""
        cam = self.camera
        _, r, u = cam.frame()
        half = cam.ortho if cam.ortho is not None else \
            math.tan(math.radians(cam.fov) / 2) * float(np.linalg.norm(cam.center - cam.eye))
        world = 2 * half / cam.height
        shift = (-_finite(dx, "drag") * r - _finite(dy, "drag") * u) * world
        self.camera = dataclasses.replace(cam, eye=cam.eye + shift, center=cam.center + shift)
        return self.changed()

    def zoom(self, factor: float) -> ViewState:
        """Magnify FACTOR times, the total against the home view clamped to [1 / MAX_ZOOM, MAX_ZOOM]."""
        f = _finite(factor, "zoom")
        if not f > 0:
            raise ViewError(f"zoom must be a positive factor, not {factor!r}")
        now = self.magnification()
        f = min(max(now * f, 1 / MAX_ZOOM), MAX_ZOOM) / now
        self.camera = self.camera.zoom(f)
        return self.changed()

    def magnification(self) -> float:
        """How many times the current view magnifies the home view (half-heights at the centre compared)."""
        def half(c):
            return c.ortho if c.ortho is not None else math.tan(math.radians(c.fov) / 2)
        if self.camera.perspective != self.home.perspective:
            return 1.0
        return half(self.home) / half(self.camera)

    def view(self, name: str, tet) -> ViewState:
        """View NAME (vfray.views: +x ... iso, auto) framing the whole mesh, in the current projection and size;
        it becomes the home view."""
        if name not in VIEW_NAMES:
            raise ViewError(f"unknown view {name!r}; views: {', '.join(VIEW_NAMES)}")
        fov = self.camera.fov
        self.camera = self.home = Camera.view(tet, name, self.camera.width, self.camera.height, fov=fov)
        return self.changed()

    def reset(self) -> ViewState:
        self.camera = resized(self.home, self.camera.width, self.camera.height)
        return self.changed()

    def projection(self, perspective: bool, fov: float = 30.0) -> ViewState:
        """Perspective with FOV degrees (clamped to [1, 120]) or orthographic, framing what the view frames now
        (the half-height at the centre kept)."""
        cam, fov = self.camera, min(max(_finite(fov, "field of view"), 1.0), 120.0)
        dist = float(np.linalg.norm(cam.center - cam.eye))
        if perspective and cam.ortho is not None:
            eye = cam.center + (cam.eye - cam.center) * (cam.ortho / math.tan(math.radians(fov) / 2)) / dist
            self.camera = dataclasses.replace(cam, eye=eye, ortho=None, fov=fov)
        elif not perspective and cam.fov is not None:
            self.camera = dataclasses.replace(cam, ortho=math.tan(math.radians(cam.fov) / 2) * dist, fov=None)
        self.home = dataclasses.replace(self.camera)
        return self.changed()

    def size(self, width, height) -> ViewState:
        """The frame's size, each side clamped to [MIN_SIZE, MAX_SIZE]."""
        w, h = clamp_size(width), clamp_size(height)
        self.camera, self.home = resized(self.camera, w, h), resized(self.home, w, h)
        return self.changed()

    # -- transfer function -----------------------------------------------------------------------------
    def set_color_nodes(self, nodes) -> ViewState:
        """The editor's colour nodes [[s, [r, g, b]], ...] (or [[s, r, g, b], ...]): s clamped to the range and
        sorted, components clamped to [0, 1]; non-finite values, a bad shape or too many nodes refused."""
        rows = []
        for i, node in enumerate(_node_list(nodes, "colour")):
            flat = [node[0], *node[1]] if len(node) == 2 and isinstance(node[1], (list, tuple)) else list(node)
            if len(flat) != 4:
                raise ViewError(f"colour node {i} must be [s, [r, g, b]], not {node!r}")
            rows.append([_finite(v, f"colour node {i}") for v in flat])
        a = np.asarray(rows, np.float64)
        a[:, 0] = np.clip(a[:, 0], *self.range)
        a[:, 1:] = np.clip(a[:, 1:], 0.0, 1.0)
        self.color = a[np.argsort(a[:, 0], kind="stable")]
        return self.changed()

    def set_opacity_nodes(self, nodes) -> ViewState:
        """The editor's opacity nodes [[s, o], ...]: s clamped to the range and sorted, o to [0, MAX_OPACITY]."""
        rows = []
        for i, node in enumerate(_node_list(nodes, "opacity")):
            if len(node) != 2:
                raise ViewError(f"opacity node {i} must be [s, o], not {node!r}")
            rows.append([_finite(v, f"opacity node {i}") for v in node])
        a = np.asarray(rows, np.float64)
        a[:, 0] = np.clip(a[:, 0], *self.range)
        a[:, 1] = np.clip(a[:, 1], 0.0, MAX_OPACITY)
        self.opacity = a[np.argsort(a[:, 0], kind="stable")]
        return self.changed()

    def set_cmap(self, name: str) -> ViewState:
        """Colormap NAME (matplotlib's or a PARAVIEW_CMAPS name) over the range, in place of the colour nodes."""
        try:
            self.color = colormap_nodes(str(name), *self.range)
        except UsageError as exc:
            raise ViewError(str(exc)) from None
        self.cmap = str(name)
        return self.changed()

    def set_unit_distance(self, d) -> ViewState:
        v = _finite(d, "unit distance")
        if not v > 0:
            raise ViewError(f"unit distance must be positive, not {d!r}")
        self.unit_distance = v
        return self.changed()

    def transfer_function(self) -> TransferFunction:
        """The TF the frame is rendered with: the colour nodes, and tau = -ln(1 - o) / D from the opacities
        (vfray.presets' mapping)."""
        tau = -np.log1p(-self.opacity[:, 1]) / self.unit_distance
        return TransferFunction(self.color.copy(), np.column_stack([self.opacity[:, 0], tau]))

    # -- array and options -----------------------------------------------------------------------------
    def set_array(self, name: str, tet) -> ViewState:
        """Array NAME (one of ARRAYS), TET the mesh prepared with it: the nodes rescaled onto its range."""
        if self.arrays and name not in self.arrays:
            raise ViewError(f"unknown array {name!r}; arrays: {', '.join(self.arrays)}")
        self.source = dataclasses.replace(self.source, scalar=name)
        return self._values(tet)

    def time_step(self, k) -> int:
        """Time step K checked: an integer in [0, time_steps) (negative from the end), else a ViewError."""
        if not self.time_steps:
            raise ViewError("the mesh's file has no time steps")
        v = _finite(k, "time step")
        if v != int(v) or not -self.time_steps <= v < self.time_steps:
            raise ViewError(f"time step must be an integer in [0, {self.time_steps - 1}], not {k!r}")
        return int(v) % self.time_steps

    def set_time_step(self, k, tet) -> ViewState:
        """Time step K (time_step checks it), TET the mesh prepared from it: the nodes rescaled onto its range."""
        self.source = dataclasses.replace(self.source, time_step=self.time_step(k))
        return self._values(tet)

    def _values(self, tet) -> ViewState:
        lo, hi = _range(tet)
        olo, span = self.range[0], self.range[1] - self.range[0]
        for table in ("color", "opacity"):
            a = getattr(self, table).copy()
            a[:, 0] = lo + (a[:, 0] - olo) / span * (hi - lo) if span > 0 else np.linspace(lo, hi, len(a))
            setattr(self, table, a)
        self.range = (lo, hi)   # the unit distance stays: it is a length, and the cells are the same
        return self.changed()

    def set_options(self, **changes) -> ViewState:
        """The render options with CHANGES (RenderOptions.with_: scheduler, precision, walls, ...), checked."""
        try:
            self.options = self.options.with_(**changes)
        except UsageError as exc:
            raise ViewError(str(exc)) from None
        return self.changed()

    def set_look(self, *, shade: bool, iso, clip) -> ViewState:
        """The page's light and cuts: SHADE the volume or not; ISO an isovalue (None: no isosurface); CLIP an x
        position (keep x <= CLIP, a plane across the mesh; None: no cut). Each a number the page sent, checked."""
        iso = () if iso is None else (_finite(iso, "isovalue"),)
        clip = () if clip is None else ((1.0, 0.0, 0.0, _finite(clip, "clip position")),)
        return self.set_options(shade=bool(shade), iso=iso, clip=clip)

    def command(self, output: str = "view.exr", device: str | None = None) -> list[str]:
        """The `vfray render` arguments that render this frame bitwise (vfray.scene.command_line)."""
        return scene.command_line(self.source, self.camera, self.transfer_function(), self.options,
                                  output=output, device=device)

    def command_text(self, output: str = "view.exr", device: str | None = None) -> str:
        return scene.command_text(self.command(output, device))


def resized(camera: Camera, width: int, height: int) -> Camera:
    """CAMERA's view at WIDTH x HEIGHT (a whole frame: dataclasses.replace alone would keep the old frame
    height and make a band)."""
    return dataclasses.replace(camera, width=int(width), height=int(height), row0=0, frame_height=None)


def clamp_size(n) -> int:
    return int(min(max(round(_finite(n, "frame size")), MIN_SIZE), MAX_SIZE))


def _range(tet) -> tuple:
    lo, hi = (float(x) for x in tet.scalar_range)
    return (lo, hi) if hi > lo else (lo - 0.5, hi + 0.5)   # a constant field: a range around its value


def _node_list(nodes, what: str) -> list:
    if not isinstance(nodes, (list, tuple)) or not nodes:
        raise ViewError(f"{what} nodes must be a non-empty list")
    if len(nodes) > MAX_NODES:
        raise ViewError(f"{len(nodes)} {what} nodes; at most {MAX_NODES}")
    for i, node in enumerate(nodes):
        if not isinstance(node, (list, tuple)):
            raise ViewError(f"{what} node {i} must be a list, not {node!r}")
    return list(nodes)


def array_names(raw) -> tuple:
    """The names the array menu offers for RAW (a readers.MeshData): each point array, then each cell array,
    a vector as its magnitude (NAME) and its components (NAME:0, NAME:1, ...), as `--scalar` takes them."""
    out = list(raw.point_data)
    for name, values in raw.vectors.items():
        out += [name, *(f"{name}:{k}" for k in range(np.shape(values)[1]))]
    out += list(raw.cell_data)
    for name, values in raw.cell_vectors.items():
        out += [name, *(f"{name}:{k}" for k in range(np.shape(values)[1]))]
    return tuple(dict.fromkeys(out))
