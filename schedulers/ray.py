"""`ray`: one work-item per ray of every visible set, the list built on the device."""

from __future__ import annotations

import numpy as np

from vfray import kernels

from .base import Footprint, Param, SchedulerBase, Work, register

PACKET_RAYS = 4   # rays per lane of a packet work-item: a lane whose ray ends takes the next (cl/vf_trace.cl)
PACKET_PARAM = Param("packet", int, 0, "rays walked side by side per work-item, one SIMD lane each (0: the device's "
                     "choice, vfray.device.Device.packet_width; 1: one ray per work-item)", metavar="W",
                     choices=(0, 1, 4, 8, 16))


def packet_width(sched, traits) -> int:
    """Lanes of trace_rays' packets (cl/vf_packet.h) for programs built with TRAITS (vfray.frame.BuildTraits): the
    scheduler's `packet`, else the device's; 1 where the packet walk does not apply (the face-buffer cache,
    float64, cell data, surfaces)."""
    if sched.cached or any(traits.has(k) for k in ("VF_DOUBLE", "VF_CELL_DATA", "VF_SURFACE")):
        return 1
    return sched.params["packet"] or traits.device.packet_width()


def trace_defines(sched, traits) -> dict:
    """trace_rays' build defines: the cache's, or the packet's width, rays per work-item and memory reads."""
    w = packet_width(sched, traits)
    if w == 1:
        return sched.cache_defines()
    gather = {"VF_GATHER_AVX512": True} if w == 16 and traits.device.packet_gather() else {}
    return {"VF_PACKET": w, "VF_PACKET_RAYS": w * PACKET_RAYS, **gather}


def launch_ray_list(sched, frame, pairs_buf, base: int, n: int, work_buf, *, group: int, wait_for=None):
    """One launch of trace_rays over pairs[base : base+n]; returns its event."""
    defines = trace_defines(sched, frame.traits)
    kern = kernels.kernel(frame.program("vf_trace.cl", defines), "trace_rays")
    items = n
    if "VF_PACKET" in defines:
        items = -(-n // defines["VF_PACKET_RAYS"])
        # a packet work-item casts VF_PACKET_RAYS rays: groups of the default size / VF_PACKET keep about as
        # many rays a group as one-ray work-items do, so that small frames still make a group per core
        if not sched.params["group"]:
            group = max(1, group // defines["VF_PACKET"])
    gs = -(-items // group) * group
    return frame.launch("traverse", kern, gs, group, frame.cam_buf, *frame.mesh.args(), *frame.tf.args(),
                        frame.visible_buf, pairs_buf, np.int32(base), np.int32(n), *frame.frags.args(),
                        work_buf, frame.stats_buf, *sched.cache_args(frame), wait_for=wait_for)


@register
class RayScheduler(SchedulerBase):
    """One work-item per ray of every visible face's visible set, the ray list built on the device.

    The foundation's distribution: the emit pass of scan_faces writes each visible set as (face, pixel)
    pairs, then trace_rays casts one ray per work-item, in launches of at most `batch`.  With
    `face_cache=hash` the work-group shares a face-buffer cache tagged per visible face."""

    name = "ray"
    PARAMS = (
        Param("batch", int, 0, "rays per launch (0: auto, 2^20; short launches keep GPU watchdogs happy)", metavar="T"),
        Param("group", int, 0, "work-group size (0: device default)", metavar="N"),
        PACKET_PARAM,
    )

    def programs(self, traits):
        return [("vf_trace.cl", trace_defines(self, traits))]

    def footprint(self, shape):
        """Per fragment: its (face, pixel) pair (8 bytes) and its cell steps (4) on the device, the steps read
        back (4); per visible face: its first pair's offset, on both sides (8)."""
        return Footprint(per_fragment=16, per_face=8)

    def trace(self, frame) -> Work:
        nv = len(frame.visible)
        n = frame.frags.count
        group = self.params["group"] or frame.device.preferred_group_size()
        batch = max(group, (self.params["batch"] or (1 << 20)) // group * group)
        face_off = np.zeros(nv, np.int32)
        np.cumsum(frame.face_count[:-1], out=face_off[1:])
        off_buf = frame.buffer(face_off.nbytes, face_off)
        pairs_buf = frame.pooled("pairs", 8 * n)
        work_buf = frame.pooled("work", 4 * n)
        prog = frame.program("vf_render.cl")
        frame.launch("scan_emit", kernels.kernel(prog, "scan_faces"), -(-nv // 16) * 16, 16, frame.cam_buf,
                     frame.mesh.points, frame.mesh.bface, frame.visible_buf, frame.bbox_buf, np.int32(nv), np.int32(1),
                     frame.frags.pix_count, frame.face_count_buf, off_buf, pairs_buf)
        for start in range(0, n, batch):
            launch_ray_list(self, frame, pairs_buf, start, min(batch, n - start), work_buf, group=group)
        frame.wait("traverse")
        work = self.read_work(frame, work_buf, n)
        return Work("work-item (one ray)", work, np.ones(n, np.int32), frame.launches("traverse"),
                    {"packet": packet_width(self, frame.traits)})
