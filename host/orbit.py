"""A turntable: N frames around a mesh, each an EXR and its PNG preview, resumable where a run stopped.

Frame k of N is the base camera (a view, raised by `elevation`) turned by `azimuth + 360 k / N` degrees
about its up vector through the centre, in one Camera.azimuth call (frame 0 with no start angle is the base
itself; elevation and azimuth commute, so this is the camera `vfray render --azimuth A --elevation E` makes).
DIR/orbit.json records what determines the images; a run into a directory holding the same manifest skips
the frames whose EXR and PNG both exist (each is written whole or not at all), so an interrupted orbit
resumes. `Orbit.render(indices)` renders any subset of frames: the frames can be split over devices."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import pathlib
import re
import time

import numpy as np

from . import movie, output, progress
from .api import Renderer, as_tf, render_options
from .camera import Camera
from .errors import OutputError, UsageError
from .version import __version__

MANIFEST = "orbit.json"
FORMAT = 1                     # the manifest's layout; a new one makes old directories "another orbit"
FRAME_DIGITS = 4               # frame_0000: at least this many digits, more for 10**4 frames and beyond
FRAME_FILE = re.compile(r"frame_\d+\.(exr|png)")
MOVIES = ("gif", "mp4")


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during an orbit: still a KeyboardInterrupt, whose message says what is done and how to resume."""


def frame_camera(base: Camera, k: int, n: int, azimuth: float = 0.0) -> Camera:
    """The camera of frame K of N: BASE turned by AZIMUTH + 360 K / N degrees about its up vector. The turn is
    reduced modulo 360 first, so frame N is frame 0, and an angle of 0 is BASE itself (Camera.azimuth(0)
    would round the eye through the centre)."""
    angle = float(azimuth) + (360.0 * k / n) % 360.0
    return base if angle == 0.0 else base.azimuth(angle)


def mesh_digest(tm) -> str:
    """SHA-256 of what the device renders of the prepared mesh TM: positions and scalar in its precision,
    the shift they are centred by, the tets and the cell scalar (readers' options all end up here), in the
    mesh's own numbering (TetMesh.in_user_order): the device's memory order does not change it."""
    h = hashlib.sha256()
    points, tets, cells = tm.in_user_order()
    for a in (points, tm.shift, tets, cells):
        if a is not None:
            a = np.ascontiguousarray(a)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
    return h.hexdigest()


def _source(src: str) -> str:
    return os.path.abspath(src) if os.path.exists(src) else src


class Orbit:
    """FRAMES frames of RENDERER's mesh with TF into DIRECTORY (made if missing), around the base camera: CAMERA
    raised by ELEVATION degrees; AZIMUTH is the first frame's turn. SCHEDULER and OPTIONS go to
    each frame's render_to_file; they do not change the image (the schedulers agree to 1e-5, bands are
    bitwise one launch), so a resumed orbit may use others."""

    def __init__(self, renderer: Renderer, directory, frames: int, camera: Camera, tf, *, elevation: float = 0.0,
                 azimuth: float = 0.0, scheduler=None, options=None, **kw):
        if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 1:
            raise UsageError("frames must be a positive integer", str(frames))
        if not isinstance(camera, Camera) or camera.is_band:
            raise UsageError(f"camera must be a whole-frame vfray.Camera, not {type(camera).__name__}")
        for name, v in (("azimuth", azimuth), ("elevation", elevation)):
            if not math.isfinite(float(v)):
                raise UsageError(f"{name} must be a finite angle", str(v))
        self.renderer, self.n = renderer, int(frames)
        # elevation 0 leaves the camera as given, bit for bit (Camera.elevation rounds the eye through the centre)
        self.base = camera.elevation(elevation) if elevation else camera
        self.azimuth, self.elevation = float(azimuth), float(elevation)
        self.tf = as_tf(tf, renderer.tet_mesh)
        # an unknown option or scheduler parameter fails here, before the directory is touched
        self.options = render_options(scheduler, options, **kw)
        self.directory = pathlib.Path(directory)
        self.digits = max(FRAME_DIGITS, len(str(self.n - 1)))

    @property
    def manifest_path(self) -> pathlib.Path:
        return self.directory / MANIFEST

    def manifest(self) -> dict:
        """What determines the frames' images, as JSON values (floats round-trip exactly)."""
        tm = self.renderer.tet_mesh
        return {"vfray_orbit": FORMAT, "vfray_version": __version__, "mesh": _source(str(tm.source)),
                "mesh_sha256": mesh_digest(tm), "scalar": tm.scalar_name, "precision": self.renderer.precision.name,
                "tf": self.tf.to_dict(), "camera": self.base.describe(), "elevation": self.elevation,
                "azimuth": self.azimuth, "frames": self.n, "width": self.base.width, "height": self.base.height,
                "surface": self._surface_manifest(),
                "frame_files": f"frame_{'#' * self.digits}.exr, .png"}

    def _surface_manifest(self) -> dict:
        """The surfaces' options as JSON values (a surface given as arrays or an object: its repr)."""
        out = {}
        for k in ("surface", "surface_color", "walls", "walls_where"):
            v = getattr(self.options, k)
            v = list(v) if isinstance(v, tuple) else v
            if v is not None:
                out[k] = v if isinstance(v, (bool, int, float, str, list)) else repr(v)
        return out

    def camera(self, k: int) -> Camera:
        return frame_camera(self.base, k, self.n, self.azimuth)

    def paths(self, k: int) -> tuple[pathlib.Path, pathlib.Path]:
        """Frame K's EXR and PNG."""
        stem = self.directory / f"frame_{k:0{self.digits}d}"
        return stem.with_suffix(".exr"), stem.with_suffix(".png")

    def done(self, k: int) -> bool:
        return all(p.is_file() for p in self.paths(k))

    def start(self, restart: bool = False) -> list[int]:
        """Make the directory and write the manifest; the frames still to render. A directory holding another
        orbit's manifest is an error unless RESTART, which removes its frames first (and renders all)."""
        d = self.directory
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot make the orbit's folder: {exc.strerror or exc}", str(d)) from None
        output.check_writable(self.manifest_path)
        mine = json.loads(json.dumps(self.manifest()))   # as it reads back
        held = self._held()
        if restart:
            for p in d.iterdir():   # another orbit's frames (of any count) would outlive this one's
                if FRAME_FILE.fullmatch(p.name) and p.is_file():
                    p.unlink()
        elif held is not None and held != mine:
            differ = sorted(k for k in mine.keys() | held.keys() if mine.get(k) != held.get(k))
            raise OutputError(f"{d} holds another orbit (different {', '.join(differ)}): give another directory, "
                              "or --restart (restart=True) to replace it", str(self.manifest_path))
        if held != mine or restart:
            output.write_json(self.manifest_path, mine)
        if held is None or restart:
            return list(range(self.n))   # frames not known to be this orbit's are rendered again
        return [k for k in range(self.n) if not self.done(k)]

    def _held(self) -> dict | None:
        """The manifest in the directory, None if there is none; unreadable: the 'another orbit' error."""
        if not self.manifest_path.exists():
            return None
        try:
            held = json.loads(self.manifest_path.read_text())
        except (OSError, ValueError):
            held = None
        if not isinstance(held, dict) or "vfray_orbit" not in held:
            return {"vfray_orbit": "not an orbit manifest"}
        return held

    def render(self, indices, bar: progress.Progress | None = None) -> list[float]:
        """Render the frames INDICES (each EXR and PNG written whole); the seconds of each. Ctrl-C raises
        Interrupted naming the frames done: only whole frames are left."""
        seconds = []
        attrs = {"vfray_mesh": str(self.renderer.tet_mesh.source)}
        try:
            for k in indices:
                exr, png = self.paths(k)
                t0 = time.perf_counter()
                self.renderer.render_to_file(exr, self.camera(k), self.tf, preview=png, options=self.options,
                                             attributes={**attrs, "vfray_frame": f"{k} of {self.n}"})
                seconds.append(time.perf_counter() - t0)
                if bar is not None:
                    bar.step()
                    bar.update(text=exr.name)
        except KeyboardInterrupt:
            if bar is not None:
                bar.close()   # before the message, which would land in the bar's line
            left = sum(not self.done(j) for j in range(self.n))
            raise Interrupted(f"interrupted: {self.n - left} of {self.n} frames are in {self.directory}; run the "
                              f"same orbit again to render the other {left}") from None
        return seconds

    def movie(self, kind: str, path, fps: float) -> pathlib.Path:
        """The frames' PNGs as a GIF or an MP4 (vfray.movie) at PATH."""
        missing = [k for k in range(self.n) if not self.done(k)]
        if missing:
            raise OutputError(f"{len(missing)} frame(s) missing for the {kind.upper()}", str(self.paths(missing[0])[1]))
        movie.WRITERS[kind](path, [self.paths(k)[1] for k in range(self.n)], fps)
        return pathlib.Path(path)


@dataclasses.dataclass
class OrbitResult:
    """What an orbit run did: frames rendered and skipped (their indices), seconds per rendered frame, the
    movies written."""

    directory: pathlib.Path
    frames: int
    rendered: list
    skipped: list
    seconds: list
    movies: list

    def summary(self) -> str:
        per = f", {sum(self.seconds) / len(self.seconds):.2f} s per frame" if self.seconds else ""
        movies = "".join(f", {m}" for m in self.movies)
        return (f"orbit of {self.frames} frames: {len(self.rendered)} rendered, {len(self.skipped)} skipped{per}; "
                f"{self.directory}{os.sep}frame_*.exr and .png{movies}")


def orbit(mesh, directory, frames: int, *, camera: Camera | None = None, tf=None, elevation: float = 0.0,
          azimuth: float = 0.0, device=None, gif=None, mp4=None, fps: float = movie.DEFAULT_FPS, restart: bool = False,
          scheduler=None, log=None, runner=None, options=None, **kw) -> OrbitResult:
    """FRAMES frames around MESH (a vfray.Mesh, or a vfray.Renderer holding one: then no DEVICE) into
    DIRECTORY: frame_0000.exr and .png, ...; CAMERA is the base (default: the 'auto' view at 512 x 512), raised
    by ELEVATION degrees, and frame k is turned AZIMUTH + 360 k / FRAMES degrees about its up. A directory
    holding the same orbit resumes it (RESTART: renders it anew); GIF and MP4 name movies of the frames at FPS
    (needs vfray[movie]). LOG takes one-line notes (None: none). RUNNER(orbit, frames, bar) renders the frames
    still to do instead of this process alone (vfray.parallel.mpi.orbit_frames). OPTIONS as vfray.render's."""
    fps = float(fps)
    movies = [(kind, path) for kind, path in zip(MOVIES, (gif, mp4)) if path is not None]
    for kind, path in movies:   # a missing extra or an unwritable path fails before any frame
        movie.check(kind, path, fps, folder=directory)
    if isinstance(mesh, Renderer):
        if device is not None:
            raise UsageError("a Renderer has its device: give device= to vfray.Renderer")
        renderer = mesh
    else:
        opts = render_options(scheduler, options, **kw)
        renderer = Renderer(mesh, device, precision=opts.precision, max_steps=opts.max_steps)
    camera = renderer.default_camera() if camera is None else camera
    o = Orbit(renderer, directory, frames, camera, tf, elevation=elevation, azimuth=azimuth, scheduler=scheduler,
              options=options, **kw)
    todo = o.start(restart)
    pending = set(todo)
    skipped = [k for k in range(o.n) if k not in pending]
    if skipped and log is not None:
        log(f"resuming the orbit in {o.directory}: {len(skipped)} of {o.n} frames already there")
    bar = progress.Progress("orbit", o.n, enabled=False if progress.QUIET else None, unit="frames", delay=0.0)
    bar.update(len(skipped))
    try:
        seconds = o.render(todo, bar) if runner is None else runner(o, todo, bar)
    finally:
        bar.close()
    written = [str(o.movie(kind, path, fps)) for kind, path in movies]
    return OrbitResult(o.directory, o.n, todo, skipped, seconds, written)
