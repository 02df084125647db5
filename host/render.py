"""The per-frame pipeline: visible faces, bounding boxes, scan conversion, the scheduler's traversal, compositing."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from . import kernels
from .camera import Camera
from .device import Device
from .errors import DeviceError, CameraError
from .tf import TransferFunction

# Slots of the device stats array (cl/vf_tet.h, cl/vf_frame.h).
STAT_LOST, STAT_BOUND, STAT_OVERFLOW, STAT_MISSING, STAT_REJECTED = range(5)
NSTATS = 8


def _cl():
    import pyopencl as cl

    return cl


def summarize(values) -> dict:
    """min / mean / max / count of per-work-item work, so load imbalance is visible."""
    v = np.asarray(values)
    if v.size == 0:
        return {"min": 0, "mean": 0.0, "max": 0, "count": 0, "imbalance": 0.0}
    mean = float(v.mean())
    return {"min": int(v.min()), "mean": mean, "max": int(v.max()), "count": int(v.size),
            "imbalance": float(v.max() / mean) if mean > 0 else 0.0}


@dataclasses.dataclass
class Frame:
    """Everything a scheduler needs to trace one frame; it launches only through `launch`."""

    renderer: "Renderer"
    camera: Camera
    width: int
    height: int
    cam_buf: object
    tf_s: object
    tf_v: object
    tf_k: int
    visible: np.ndarray        # (nv,) boundary half-faces that may be entered, sorted
    visible_buf: object
    bbox: np.ndarray           # (nv, 4) int32 pixel boxes (i0, j0, i1, j1), exclusive ends
    bbox_buf: object
    face_count: np.ndarray     # (nv,) visible-set size of each visible face
    pix_count_buf: object
    pix_off_buf: object
    pix_fill_buf: object
    frag_c: object
    frag_z: object
    frag_k: object
    n_frags: int
    stats_buf: object
    launcher: kernels.Launcher
    host_seconds: float = 0.0  # host work done by the scheduler (pixList building)

    @property
    def device(self) -> Device:
        return self.renderer.device

    def program(self, source: str, defines: dict | None = None):
        return self.renderer.program(source, defines)

    def launch(self, label, kern, global_size, local_size, *args, wait_for=None):
        return self.launcher.launch(label, kern, global_size, local_size, *args, wait_for=wait_for)

    def mesh_args(self) -> tuple:
        r = self.renderer
        return (r.points_buf, r.tets_buf, r.nbr_buf, np.int32(r.max_steps))

    def tf_args(self) -> tuple:
        return (self.tf_s, self.tf_v, np.int32(self.tf_k))

    def frag_args(self) -> tuple:
        return (self.pix_count_buf, self.pix_off_buf, self.pix_fill_buf, self.frag_c, self.frag_z, self.frag_k)

    def buffer(self, nbytes: int, host=None):
        return self.renderer.buffer(nbytes, host)


@dataclasses.dataclass
class RenderResult:
    image: np.ndarray   # (H, W, 4) float32 premultiplied RGBA, row 0 on top
    stats: dict


class Renderer:
    """A mesh resident on one device; renders frames with any scheduler."""

    def __init__(self, mesh, device: Device, *, max_steps: int | None = None, defines: dict | None = None):
        cl = _cl()
        self.mesh = mesh
        self.device = device
        self.ctx = device.context
        self.queue = device.queue
        ntets = int(mesh.tets.shape[0])
        # A straight line crosses a convex cell once, so no ray can take more steps than there are tets.
        self.max_steps = int(max_steps if max_steps is not None else max(ntets, 1))
        # The device holds the mesh centred on its bounding box: float32 positions (and the
        # depths and face planes computed from them) keep their precision far from the origin.
        self.shift = 0.5 * (np.asarray(mesh.bounds[0], np.float64) + np.asarray(mesh.bounds[1], np.float64))
        points = np.array(mesh.points, dtype=np.float32)
        points[:, :3] = (mesh.points[:, :3].astype(np.float64) - self.shift).astype(np.float32)
        tets = np.ascontiguousarray(mesh.tets, dtype=np.int32)
        nbr = np.ascontiguousarray(mesh.nbr, dtype=np.int32).reshape(-1)
        boundary = np.ascontiguousarray(mesh.boundary, dtype=np.int32)
        self.device_mesh_bytes = points.nbytes + tets.nbytes + nbr.nbytes + boundary.nbytes
        need = self.device_mesh_bytes
        if need > device.global_mem_bytes or max(points.nbytes, tets.nbytes, nbr.nbytes) > device.max_alloc_bytes:
            raise DeviceError(f"mesh needs {need} bytes of device memory, the device has {device.global_mem_bytes}"
                              f" (largest buffer {device.max_alloc_bytes})", device.name)
        mf = cl.mem_flags
        self.points_buf = cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=points)
        self.tets_buf = cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=tets)
        self.nbr_buf = cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=nbr)
        self.boundary_buf = cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=boundary) if boundary.size else None
        self.n_boundary = int(boundary.size)
        self.build_seconds = 0.0
        self.defines = dict(defines or {})  # added to every program (e.g. the profiling knobs)
        self._pool: dict = {}

    def camera_struct(self, camera: Camera) -> np.ndarray:
        return camera.device_struct(self.mesh.bounds, self.shift)

    # -- buffers and programs -------------------------------------------------
    def buffer(self, nbytes: int, host=None):
        cl = _cl()
        nbytes = max(int(nbytes), 4)
        if nbytes > self.device.max_alloc_bytes:
            raise DeviceError(f"a frame buffer needs {nbytes} bytes, the device allows {self.device.max_alloc_bytes} per buffer"
                              " (use a smaller image)", self.device.name)
        mf = cl.mem_flags
        if host is not None:
            return cl.Buffer(self.ctx, mf.READ_WRITE | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(host))
        return cl.Buffer(self.ctx, mf.READ_WRITE, nbytes)

    def pooled(self, name: str, nbytes: int):
        """A buffer reused across frames, grown when a frame needs more."""
        buf = self._pool.get(name)
        if buf is None or buf.size < nbytes:
            buf = self.buffer(max(nbytes, 4))
            self._pool[name] = buf
        return buf

    def program(self, source: str, defines: dict | None = None):
        before = len(kernels.BUILD_SECONDS)
        prog = kernels.build(self.ctx, source, {**self.defines, **(defines or {})})
        if len(kernels.BUILD_SECONDS) > before:
            self.build_seconds += list(kernels.BUILD_SECONDS.values())[-1]
        return prog

    def warm_build(self, scheduler) -> float:
        """Build every program the frame and SCHEDULER use; returns the seconds spent building."""
        t0 = self.build_seconds
        self.program("vf_render.cl")
        for source, defines in scheduler.programs():
            self.program(source, defines)
        return self.build_seconds - t0

    # -- one frame ------------------------------------------------------------
    def render(self, camera: Camera, tf: TransferFunction, scheduler) -> RenderResult:
        cl = _cl()
        q = self.queue
        W, H = camera.width, camera.height
        launcher = kernels.Launcher(q)
        timings = {}
        t_start = time.perf_counter()
        build_before = self.build_seconds
        self.warm_build(scheduler)
        build_s = self.build_seconds - build_before
        t_frame = time.perf_counter()
        prog = self.program("vf_render.cl")

        cam_host = self.camera_struct(camera)
        cam_buf = cl.Buffer(self.ctx, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=cam_host)
        bs, bv = tf.breakpoints()
        tf_s = self.buffer(bs.nbytes, bs)
        tf_v = self.buffer(bv.nbytes, bv)
        stats_buf = self.buffer(4 * NSTATS, np.zeros(NSTATS, np.int32))

        # Kernel 1: visible faces (seed §5.1).
        nb = self.n_boundary
        vis_buf = self.pooled("visible", 4 * nb)
        nvis_buf = self.buffer(4, np.zeros(1, np.int32))
        if nb:
            launcher.launch("visible_faces", kernels.kernel(prog, "visible_faces"), _round(nb, 64), 64,
                            cam_buf, self.points_buf, self.tets_buf, self.boundary_buf, np.int32(nb), vis_buf, nvis_buf)
        nvis = np.zeros(1, np.int32)
        launcher.copy("readback", nvis, nvis_buf, is_blocking=True)
        nv = int(nvis[0])
        visible = np.zeros(nv, np.int32)
        if nv:
            launcher.copy("readback", visible, vis_buf, is_blocking=True)
            visible.sort()  # atomics appended in any order; sorted lists make every stat reproducible
            launcher.copy("upload", vis_buf, visible)
        t1 = time.perf_counter()
        timings["visible_faces"] = t1 - t_frame

        # Kernel 2 and the scan conversion (count pass).
        npix = W * H
        bbox_buf = self.pooled("bbox", 16 * max(nv, 1))
        face_count_buf = self.pooled("face_count", 4 * max(nv, 1))
        self.face_count_buf = face_count_buf
        pix_count_buf = self.pooled("pix_count", 4 * npix)
        launcher.fill("scan", pix_count_buf, np.int32(0), 4 * npix)
        if nv:
            launcher.launch("bbox", kernels.kernel(prog, "face_bbox"), _round(nv, 64), 64,
                            cam_buf, self.points_buf, self.tets_buf, vis_buf, np.int32(nv), bbox_buf)
            launcher.launch("scan", kernels.kernel(prog, "scan_faces"), _round(nv, 16), 16,
                            cam_buf, self.points_buf, self.tets_buf, vis_buf, bbox_buf, np.int32(nv), np.int32(0),
                            pix_count_buf, face_count_buf, face_count_buf, bbox_buf)  # the last two: emit only
        pix_count = np.empty(npix, np.int32)
        launcher.copy("readback", pix_count, pix_count_buf, is_blocking=True)
        bbox = np.zeros((nv, 4), np.int32)
        face_count = np.zeros(nv, np.int32)
        if nv:
            launcher.copy("readback", bbox, bbox_buf, is_blocking=True)
            launcher.copy("readback", face_count, face_count_buf, is_blocking=True)
        pix_off = np.zeros(npix, np.int64)
        np.cumsum(pix_count[:-1], out=pix_off[1:])
        n_frags = int(pix_off[-1] + pix_count[-1]) if npix else 0
        if n_frags >= 2**31:
            raise DeviceError(f"{n_frags} ray segments exceed the 2^31 fragment limit", f"{W}x{H}")
        # per-pixel counts, offsets, fill and the image; 24 bytes per fragment; the ray lists
        need = npix * (12 + 16) + n_frags * (24 + 12) + self.device_mesh_bytes
        if need > self.device.global_mem_bytes:
            raise DeviceError(f"this frame needs about {need} bytes of device memory ({n_frags} ray segments at "
                              f"{W}x{H}), the device has {self.device.global_mem_bytes}", "use a smaller image")
        pix_off_buf = self.pooled("pix_off", 4 * npix)
        launcher.copy("upload", pix_off_buf, pix_off.astype(np.int32))
        pix_fill_buf = self.pooled("pix_fill", 4 * npix)
        launcher.fill("scan", pix_fill_buf, np.int32(0), 4 * npix)
        frag_c = self.pooled("frag_c", 16 * max(n_frags, 1))
        frag_z = self.pooled("frag_z", 4 * max(n_frags, 1))
        frag_k = self.pooled("frag_k", 4 * max(n_frags, 1))
        q.finish()
        t2 = time.perf_counter()
        timings["scan"] = t2 - t1

        frame = Frame(self, camera, W, H, cam_buf, tf_s, tf_v, len(bs), visible, vis_buf, bbox, bbox_buf, face_count,
                      pix_count_buf, pix_off_buf, pix_fill_buf, frag_c, frag_z, frag_k, n_frags, stats_buf, launcher)
        sched_stats = scheduler.trace(frame) if n_frags else scheduler.empty_stats()
        q.finish()
        t3 = time.perf_counter()
        timings["traverse"] = t3 - t2

        image_buf = self.pooled("image", 16 * npix)
        launcher.launch("composite", kernels.kernel(prog, "composite"), _round(npix, 64), 64,
                        np.int32(npix), pix_count_buf, pix_off_buf, pix_fill_buf, frag_c, frag_z, frag_k,
                        image_buf, stats_buf)
        q.finish()
        t4 = time.perf_counter()
        timings["composite"] = t4 - t3
        image = np.empty((H, W, 4), np.float32)
        launcher.copy("readback", image, image_buf, is_blocking=True)
        dev_stats = np.empty(NSTATS, np.int32)
        launcher.copy("readback", dev_stats, stats_buf, is_blocking=True)
        t5 = time.perf_counter()
        timings["readback"] = t5 - t4
        timings["build"] = build_s
        timings["total"] = t5 - t_frame

        dev_times = launcher.device_seconds()
        cell_steps = int(sched_stats.pop("cell_steps", 0))
        rays = int(np.count_nonzero(pix_count))
        stats = {
            "width": W, "height": H,
            "rays": rays,
            "segments": n_frags,
            "cell_steps": cell_steps,
            "steps_per_s": cell_steps / timings["traverse"] if timings["traverse"] > 0 else 0.0,
            "rays_per_s": rays / timings["traverse"] if timings["traverse"] > 0 else 0.0,
            # every way a ray can fail to be integrated in full; each must stay 0
            "lost_rays": int(dev_stats[STAT_LOST] + dev_stats[STAT_MISSING] + dev_stats[STAT_OVERFLOW] + dev_stats[STAT_BOUND]),
            "lost_detail": {"step_bound": int(dev_stats[STAT_BOUND]), "no_exit": int(dev_stats[STAT_LOST]),
                            "untraced": int(dev_stats[STAT_MISSING]),
                            "overflow": int(dev_stats[STAT_OVERFLOW]), "rejected": int(dev_stats[STAT_REJECTED])},
            "visible_faces": nv,
            "max_depth_complexity": int(pix_count.max()) if npix else 0,
            "timings_s": timings,
            "device_s": dev_times,
            "launches": dict(launcher.counts),
            "scheduler_stats": sched_stats,
        }
        return RenderResult(image, stats)


def _round(n: int, m: int) -> int:
    return int(math.ceil(max(n, 1) / m) * m)


def render(mesh, camera: Camera, tf, scheduler="ray", device=None, **params) -> RenderResult:
    """One-call rendering for library use: MESH a TetMesh, TF a TransferFunction or its dict,
    SCHEDULER a name (with PARAMS) or a scheduler object, DEVICE a SPEC or an open Device."""
    from . import tf as tfmod
    from .device import open_device
    from vfray.schedulers import create

    dev = device if isinstance(device, Device) else open_device(device)
    sched = create(scheduler, **params) if isinstance(scheduler, str) else scheduler
    tf = tfmod.from_dict(tf) if isinstance(tf, dict) else tf
    key = id(mesh)
    r = _RENDERERS.get((key, id(dev)))
    if r is None or r.mesh is not mesh:
        r = Renderer(mesh, dev)
        _RENDERERS[(key, id(dev))] = r
    return r.render(camera, tf, sched)


_RENDERERS: dict = {}
