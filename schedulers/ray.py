"""`ray`: one work-item per ray of every visible set, the list built on the device."""

from __future__ import annotations

import numpy as np

from vfray import kernels

from .base import Footprint, Param, SchedulerBase, Work, register
from .packets import PACKET_PARAM, packet_width, trace_defines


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
        # one pixel per work unit: a read-only view, no array of ones as long as the frame's rays
        return Work("work-item (one ray)", work, np.broadcast_to(np.int32(1), work.shape), frame.launches("traverse"),
                    {"packet": packet_width(self, frame.traits)})
