"""What a scheduler may touch in one frame, grouped the way the kernels take it: mesh, transfer function, fragments.

The renderer builds a `Frame` after the per-frame stages every scheduler shares (visible
faces, bounding boxes, scan conversion: seed §5.1 kernels 1 and 2); the scheduler's
traversal sees only this object, never the renderer behind it."""

from __future__ import annotations

import dataclasses

import numpy as np

from .camera import Camera
from .device import Device
from .errors import DeviceError
from .kernels import Launcher


class BufferPool:
    """Device buffers of one renderer: per-frame ones, and named ones reused across frames
    (grown when a frame needs more)."""

    def __init__(self, device: Device):
        self.device = device
        self._named: dict = {}

    def buffer(self, nbytes: int, host=None):
        import pyopencl as cl

        nbytes = max(int(nbytes), 4)
        if nbytes > self.device.max_alloc_bytes:
            raise DeviceError(f"a frame buffer needs {nbytes} bytes, the device allows {self.device.max_alloc_bytes} "
                              "per buffer (use a smaller image)", self.device.name)
        mf = cl.mem_flags
        if host is not None:
            return cl.Buffer(self.device.context, mf.READ_WRITE | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(host))
        return cl.Buffer(self.device.context, mf.READ_WRITE, nbytes)

    def pooled(self, name: str, nbytes: int):
        buf = self._named.get(name)
        if buf is None or buf.size < nbytes:
            buf = self.buffer(max(nbytes, 4))
            self._named[name] = buf
        return buf

    def sizes(self) -> dict[str, int]:
        """Bytes of each reused buffer, by name."""
        return {name: int(b.size) for name, b in self._named.items()}

    def nbytes(self) -> int:
        """Bytes held by the reused buffers: after a frame, that frame's largest need."""
        return sum(int(b.size) for b in self._named.values())


def device_points(mesh) -> np.ndarray:
    """The float4 array (x, y, z, scalar) of MESH (a TetMesh) the device holds, in its precision: the positions
    centred on the bounding box (TetMesh.centred) and the point scalar."""
    points = np.empty((len(mesh.points), 4), mesh.precision.dtype)
    points[:, :3], points[:, 3] = mesh.centred, mesh.points[:, 3]
    return points


@dataclasses.dataclass(frozen=True)
class DeviceMesh:
    """The mesh on the device (the kernels' VF_MESH_ARGS, vfray.layout) and the host arrays it was uploaded from."""

    points: object          # float4 (x, y, z, scalar), centred on the bounding box (in a frame: what the
                            # traversal reads, the per-frame projection in orthographic frames)
    tets: object            # packed uint words: XOR of the vertex ids, four neighbour ids (cl/vf_mesh.h)
    bface: object           # int4 (A, B, C, tet) per external face, outward order
    max_steps: int          # step bound per ray segment
    host: object            # the TetMesh
    shift: np.ndarray       # float64 centring shift: device position = world position - shift
    cell_s: object = None   # cell data: the scalar of each tet (VF_CELL_DATA), else None

    def args(self) -> tuple:
        base = (self.points, self.tets, self.bface, np.int32(self.max_steps))
        return base if self.cell_s is None else base + (self.cell_s,)

    def with_scalar(self, queue, mesh) -> DeviceMesh:
        """This mesh with MESH's scalar: MESH is the same prepared mesh (points, tets) with another array of the
        same kind (point or cell data). The points' float4 buffer (x, y, z, scalar) is written anew on QUEUE and
        the cell values where they are; the tets, their neighbours and the boundary stay on the device."""
        import pyopencl as cl

        old = self.host
        if mesh.tets.shape != old.tets.shape or not np.array_equal(mesh.tets, old.tets) or \
                not np.array_equal(mesh.centred, old.centred):
            raise DeviceError("another array changed the mesh itself (cells dropped for NaN?): load it anew",
                              str(mesh.scalar_name))
        if (mesh.cell_scalar is None) != (self.cell_s is None):
            raise DeviceError("point and cell data use different kernels: another Renderer renders the other kind",
                              str(mesh.scalar_name))
        cl.enqueue_copy(queue, self.points, device_points(mesh))
        if self.cell_s is not None:
            cl.enqueue_copy(queue, self.cell_s, np.ascontiguousarray(mesh.cell_scalar, mesh.precision.dtype))
        queue.finish()
        return dataclasses.replace(self, host=mesh)

    def centred_points(self) -> np.ndarray:
        """(n, 3) float64 copies of the device's centred positions (float32 unless the precision is double)."""
        return self.host.centred.astype(np.float64)

    def halffaces(self, faces: np.ndarray) -> np.ndarray:
        """The host mesh's half-face ids (tet*4 + face) of external faces FACES (indices into bface)."""
        return self.host.boundary[np.asarray(faces, dtype=np.int64)]


@dataclasses.dataclass(frozen=True)
class TFTable:
    """The merged breakpoint table of the transfer function (the kernels' VF_TF_ARGS)."""

    breaks: object   # K float breakpoints
    values: object   # K float4 (r, g, b, tau)
    count: int       # K

    def args(self) -> tuple:
        return (self.breaks, self.values, np.int32(self.count))


@dataclasses.dataclass(frozen=True)
class Fragments:
    """Per-pixel fragment slots counted by the scan (the kernels' VF_FRAG_ARGS): one per (visible face, pixel)."""

    pix_count: object
    pix_off: object
    pix_fill: object
    color: object   # float4 colour, alpha
    depth: object   # entry depth
    face: object    # visible (external) face, an index into the bface table (depth ties)
    count: int      # fragments in the frame
    steps: object = None   # each fragment's cell steps (VF_AOV: the `steps` AOV), else None
    hits: object = None    # each fragment's first opaque layer's depth (VF_AOV: the `hit` AOV), else None
    surf_t: object = None  # each pixel's first surface hit, the rays' far end (VF_SURFACE), else None
    look: tuple = ()       # the clip planes, the light, the isovalues (VF_CLIP, VF_SHADE, VF_ISO: vfray.look.frag_args)

    def args(self, surface: bool = True) -> tuple:
        """VF_FRAG_ARGS (SURFACE False: without the rays' limits, the surface's depths and the clip planes, as
        the compositing takes them)."""
        base = (self.pix_count, self.pix_off, self.pix_fill, self.color, self.depth, self.face)
        base += () if self.steps is None else (self.steps, self.hits)
        if not surface:
            return base
        return base + ((self.surf_t,) if self.surf_t is not None else ()) + self.look


@dataclasses.dataclass(frozen=True)
class BuildTraits:
    """What a scheduler's programs depend on beyond its own parameters: the device, and the defines every
    program of the pipeline is built with (layout, precision, cell data, AOVs, surfaces)."""

    device: Device
    defines: dict

    def has(self, name: str) -> bool:
        return bool(self.defines.get(name))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Frame:
    """One frame's inputs to the traversal; a scheduler launches and reads back only through it."""

    camera: Camera
    cam_buf: object
    cam_struct: np.ndarray       # the host copy of cam_buf (CAMERA_DTYPE)
    mesh: DeviceMesh
    tf: TFTable
    frags: Fragments
    visible: np.ndarray          # (nv,) external faces (indices into mesh.bface) that may be entered, sorted
    visible_buf: object
    bbox: np.ndarray             # (nv, 4) int32 pixel boxes (i0, j0, i1, j1), exclusive ends
    bbox_buf: object
    face_count: np.ndarray       # (nv,) visible-set size of each visible face
    face_count_buf: object
    stats_buf: object            # int32 VF_STAT_* slots (vfray.stats)
    device: Device
    launcher: Launcher
    pool: BufferPool
    build: object                # (source, defines) -> cl.Program, built once and cached
    traits: BuildTraits          # what its programs are built for (Scheduler.programs)
    counters: dict = dataclasses.field(default_factory=dict)

    @property
    def width(self) -> int:
        return self.camera.width

    @property
    def height(self) -> int:
        return self.camera.height

    def program(self, source: str, defines: dict | None = None):
        return self.build(source, defines)

    def launch(self, label, kern, global_size, local_size, *args, wait_for=None):
        return self.launcher.launch(label, kern, global_size, local_size, *args, wait_for=wait_for)

    def read(self, label: str, host, buf, **kw):
        return self.launcher.read(label, host, buf, **kw)

    def upload(self, label: str, buf, host, **kw):
        return self.launcher.upload(label, buf, host, **kw)

    def wait(self, label: str) -> None:
        """Until every launch of LABEL has run (with progress when that takes long)."""
        from .progress import wait_events

        wait_events(label, self.launcher.events.get(label, []))

    def launches(self, label: str) -> int:
        """How many launches of LABEL this band made."""
        return int(self.launcher.counts[label])

    def busy_seconds(self, label: str) -> float:
        """The device time of LABEL's launches so far (their profiling events; waits for them)."""
        return sum((e.profile.end - e.profile.start) * 1e-9 for e in self.launcher.events.get(label, []))

    def buffer(self, nbytes: int, host=None):
        return self.pool.buffer(nbytes, host)

    def pooled(self, name: str, nbytes: int):
        return self.pool.pooled(name, nbytes)

    def counter(self, name: str, n: int):
        """A zeroed int32[n] device counter for this frame (made on first use), read back with read_counter."""
        if name not in self.counters:
            self.counters[name] = self.pool.buffer(4 * n, np.zeros(n, np.int32))
        return self.counters[name]

    def read_counter(self, name: str, n: int) -> np.ndarray | None:
        if name not in self.counters:
            return None
        out = np.empty(n, np.int32)
        self.read("readback", out, self.counters[name])
        return out


class WholeFrame:
    """A frame held whole in memory, filled band by band (`keep` is the bands' sink): the (H, W, 4) image and,
    with AOV, its depth, steps, fragments and hit; `nbytes` is what it holds (the budget's sink bytes)."""

    def __init__(self, camera: Camera, dtype, aov: bool = False):
        H, W = camera.height, camera.width
        self.image = np.empty((H, W, 4), dtype)
        self.aovs = {"depth": np.empty((H, W), dtype), "steps": np.empty((H, W), np.uint32),
                     "fragments": np.empty((H, W), np.uint32), "hit": np.empty((H, W), dtype)} if aov else None
        self.nbytes = self.image.nbytes + (sum(a.nbytes for a in self.aovs.values()) if aov else 0)

    def keep(self, row0: int, rows, extra=None) -> None:
        self.image[row0:row0 + len(rows)] = rows
        for k, v in (extra or {}).items():
            self.aovs[k][row0:row0 + len(rows)] = v

