"""The look-at camera (gluLookAt convention), its default framing, and its device struct."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .errors import CameraError

# Mirrors vf_camera in cl/vf_camera.h (a test checks it on the device).
CAMERA_DTYPE = np.dtype([
    ("origin", np.float32, 4), ("right", np.float32, 4), ("up", np.float32, 4),
    ("forward", np.float32, 4), ("scale", np.float32, 4), ("size", np.int32, 4),
])
# The same struct in float64 builds (cl/vf_real.h): real4 is a double4, 32-byte aligned, so the struct's
# size rounds up to 192.
CAMERA_DTYPE_DOUBLE = np.dtype({
    "names": ["origin", "right", "up", "forward", "scale", "size"],
    "formats": [(np.float64, 4)] * 5 + [(np.int32, 4)],
    "offsets": [0, 32, 64, 96, 128, 160], "itemsize": 192,
})


def camera_dtype(precision=None) -> np.dtype:
    """vf_camera's layout in PRECISION (vfray.precision; None: single)."""
    return CAMERA_DTYPE_DOUBLE if precision is not None and precision.double else CAMERA_DTYPE


@dataclasses.dataclass
class Camera:
    """eye, center, up; exactly one of `ortho` (half-height) and `fov` (vertical degrees).

    A band view (`band`) is the same camera restricted to rows row0 .. row0 + height of a
    frame frame_height rows high: every pixel keeps its ray, so bands render the frame's pixels."""

    eye: tuple
    center: tuple
    up: tuple
    width: int
    height: int
    ortho: float | None = None
    fov: float | None = None
    row0: int = 0                      # a band view's first row in the frame
    frame_height: int | None = None    # the frame's height (None: this camera is the whole frame)

    def __post_init__(self):
        self.eye = np.asarray(self.eye, dtype=np.float64).reshape(3)
        self.center = np.asarray(self.center, dtype=np.float64).reshape(3)
        self.up = np.asarray(self.up, dtype=np.float64).reshape(3)
        if not (isinstance(self.width, (int, np.integer)) and isinstance(self.height, (int, np.integer))):
            raise CameraError("image width and height must be integers", f"{self.width}x{self.height}")
        if self.width <= 0 or self.height <= 0:
            raise CameraError("image width and height must be positive", f"{self.width}x{self.height}")
        if self.width * self.height > 2**31 - 1:
            raise CameraError(f"image has {self.width * self.height:,} pixels, the limit is 2^31 - 1 "
                              "(the kernels' int32 pixel indices)", f"{self.width}x{self.height}")
        if self.frame_height is None:
            self.frame_height = self.height
        if not (0 <= self.row0 and self.row0 + self.height <= self.frame_height):
            raise CameraError("band outside the frame", f"rows {self.row0}+{self.height} of {self.frame_height}")
        for name in ("eye", "center", "up"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise CameraError(f"--{name} is not finite", str(getattr(self, name)))
        if (self.ortho is None) == (self.fov is None):
            raise CameraError("give exactly one of --ortho HALF_HEIGHT and --fov DEGREES")
        if self.ortho is not None and not (math.isfinite(self.ortho) and self.ortho > 0):
            raise CameraError("--ortho half-height must be positive", str(self.ortho))
        if self.fov is not None and not (0 < self.fov < 180):
            raise CameraError("--fov must lie in (0, 180) degrees", str(self.fov))
        d = self.center - self.eye
        if not np.linalg.norm(d) > 0:
            raise CameraError("--eye equals --center: no view direction", str(self.eye))
        f = d / np.linalg.norm(d)
        r = np.cross(f, self.up)
        if not np.linalg.norm(r) > 1e-9 * max(np.linalg.norm(self.up), 1e-300):
            raise CameraError("--up is parallel to the view direction", f"up {self.up}, view {f}")

    @property
    def perspective(self) -> bool:
        return self.fov is not None

    @property
    def is_band(self) -> bool:
        return self.height != self.frame_height

    def band(self, row0: int, rows: int) -> Camera:
        """The view of frame rows row0 .. row0 + rows (of the whole frame, whatever this camera is)."""
        return dataclasses.replace(self, height=int(rows), row0=int(row0))

    def whole(self) -> Camera:
        """The whole frame this camera (or band view) belongs to."""
        if not self.is_band:
            return self
        return dataclasses.replace(self, height=self.frame_height, row0=0, frame_height=None)

    def frame(self):
        """(f, r, u): forward, right, true up (gluLookAt)."""
        f = self.center - self.eye
        f = f / np.linalg.norm(f)
        r = np.cross(f, self.up)
        r = r / np.linalg.norm(r)
        u = np.cross(r, f)
        return f, r, u

    def half_extents(self) -> tuple[float, float]:
        aspect = self.width / self.frame_height  # the frame's, in a band view too
        h = self.ortho if self.ortho is not None else math.tan(math.radians(self.fov) / 2)
        return h * aspect, h

    def device_struct(self, bounds=None, shift=None, precision=None) -> np.ndarray:
        """The vf_camera struct.  Orthographic rays start on a plane behind which all of `bounds` lies.

        `shift` is subtracted from every position (the device holds the mesh centred on it); PRECISION
        (vfray.precision) gives the layout, single by default."""
        f, r, u = self.frame()
        sx, sy = self.half_extents()
        origin = self.eye.copy()
        tmin = -np.inf
        if self.perspective:
            tmin = 0.0
        elif bounds is not None:
            lo, hi = np.asarray(bounds, dtype=np.float64)
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            # the plane just behind the mesh: depths t then start near 0, so float32 keeps
            # the differences of depths (cell lengths) precise
            depth = (corners - self.eye) @ f
            back = depth.min() - 1e-3 * np.linalg.norm(hi - lo) - 1e-30
            origin = self.eye + back * f
        s = np.zeros(1, camera_dtype(precision))
        s["origin"][0, :3] = origin - (0.0 if shift is None else np.asarray(shift, dtype=np.float64))
        s["right"][0, :3] = r
        s["up"][0, :3] = u
        s["forward"][0, :3] = f
        s["scale"][0] = (sx, sy, tmin if np.isfinite(tmin) else -np.inf, 1.0 if self.perspective else 0.0)
        s["size"][0] = (self.width, self.height, self.row0, self.frame_height)
        return s

    @classmethod
    def view(cls, mesh, name: str = "auto", width: int = 512, height: int = 512, *, fov: float | None = None
             ) -> Camera:
        """The camera of view NAME of MESH (a vfray.Mesh or a prepared TetMesh) framing all of it: one of
        vfray.views.VIEWS (+z looks toward -z with +y up; +y and +x have +z up; iso looks from the (+1, +1, +1)
        diagonal) or 'auto', the one whose orthographic silhouette is largest. Orthographic, or perspective
        with FOV degrees."""
        from . import views

        tm = mesh.prepared() if hasattr(mesh, "prepared") else mesh
        return cls(width=width, height=height, **views.framing(tm, name, width, height, fov=fov))

    def azimuth(self, deg: float) -> Camera:
        """The eye turned by DEG about the up vector through the centre (a turntable step)."""
        up = self.up / np.linalg.norm(self.up)
        return dataclasses.replace(self, eye=self.center + _rotate(self.eye - self.center, up, float(deg)))

    def elevation(self, deg: float) -> Camera:
        """The eye raised by DEG toward the up vector (negative: lowered) about the centre; its angle above the
        plane across the up vector is clamped to ±89° so that the up vector never meets the view."""
        up = self.up / np.linalg.norm(self.up)
        v = self.eye - self.center
        dist = float(np.linalg.norm(v))
        now = math.degrees(math.asin(max(-1.0, min(1.0, float(np.dot(v, up)) / dist))))
        target = math.radians(max(-MAX_ELEVATION, min(MAX_ELEVATION, now + float(deg))))
        flat = v - np.dot(v, up) * up
        flat = flat / np.linalg.norm(flat)
        return dataclasses.replace(self, eye=self.center + dist * (math.cos(target) * flat + math.sin(target) * up))

    def zoom(self, factor: float) -> Camera:
        """Magnified FACTOR times: a smaller orthographic half-height, or a narrower perspective angle
        (ParaView's Zoom: the eye stays where it is)."""
        factor = float(factor)
        if not (math.isfinite(factor) and factor > 0):
            raise CameraError("--zoom must be a positive factor", str(factor))
        if self.ortho is not None:
            return dataclasses.replace(self, ortho=self.ortho / factor)
        return dataclasses.replace(self, fov=math.degrees(2 * math.atan(math.tan(math.radians(self.fov) / 2) / factor)))

    def describe(self) -> dict:
        out = {"eye": self.eye.tolist(), "center": self.center.tolist(), "up": self.up.tolist(),
               "width": self.width, "height": self.height, "ortho": self.ortho, "fov": self.fov}
        if self.is_band:
            out.update(row0=self.row0, frame_height=self.frame_height)
        return out


MAX_ELEVATION = 89.0   # Camera.elevation's clamp, degrees


def _rotate(v: np.ndarray, axis: np.ndarray, deg: float) -> np.ndarray:
    """V rotated by DEG about the unit AXIS (Rodrigues)."""
    t = math.radians(deg)
    return v * math.cos(t) + np.cross(axis, v) * math.sin(t) + axis * np.dot(axis, v) * (1 - math.cos(t))


def default_camera(bounds, width: int, height: int, *, eye=None, center=None, up=None, ortho=None, fov=None) -> Camera:
    """Frame the whole mesh: orthographic, looking down -z, up +y, half-height = bounding-sphere radius.

    Any given argument overrides its default."""
    lo, hi = np.asarray(bounds, dtype=np.float64)
    c = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo)) or 1.0
    center = c if center is None else center
    if eye is None:
        eye = np.asarray(center, dtype=np.float64) + np.array([0.0, 0.0, 2.0 * radius])
    up = (0.0, 1.0, 0.0) if up is None else up
    if ortho is None and fov is None:
        ortho = radius
    return Camera(eye=eye, center=center, up=up, width=width, height=height, ortho=ortho, fov=fov)


def project_pixels(camera: Camera, points: np.ndarray) -> np.ndarray:
    """(n, 2) continuous pixel coordinates (column, row; centres at integers; rows from a band's first)
    of world points (float64).

    The same mapping as cam_pixel in cl/vf_camera.h; only used for grouping, never for coverage."""
    f, r, u = camera.frame()
    sx, sy = camera.half_extents()
    q = np.asarray(points, dtype=np.float64)[:, :3] - camera.eye
    X, Y = q @ r, q @ u
    if camera.perspective:
        Z = q @ f
        with np.errstate(divide="ignore", invalid="ignore"):
            X, Y = X / Z, Y / Z
    W, H = camera.width, camera.frame_height
    return np.stack([(X / sx + 1) * 0.5 * W - 0.5, (1 - Y / sy) * 0.5 * H - 0.5 - camera.row0], axis=1)
