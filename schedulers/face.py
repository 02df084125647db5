"""`face`: VFRay-GPU (seed §5.1) — one work-item per visible face; with the cache, VFRay-Cell-Face (§6.3)."""

from __future__ import annotations

import numpy as np

from vfray import kernels

from .base import Footprint, Param, SchedulerBase, Work, register
from .packets import PACKET_PARAM, PACKET_RAYS, packet_defines


@register
class FaceScheduler(SchedulerBase):
    """One work-item per visible face: it scan-converts its bounding box and casts every ray of its visible set.

    Seed §5.1 (Maximo et al. 2008).  Visible sets vary greatly in size, so the work per
    work-item is badly imbalanced; the face-buffer cache (`face_cache=hash`, one table per
    work-item in __local memory, flushed at each visible face) is VFRay-Cell-Face (§6.3)."""

    name = "face"
    PARAMS = (
        Param("batch", int, 0, "visible faces per launch (0: auto: all up to 4096, else an eighth; GPU watchdogs)",
              metavar="T"),
        Param("group", int, 0, "work-group size (0: auto; with the cache, group x cache_size tables must fit in "
              "local memory)", metavar="N"),
        PACKET_PARAM,
    )

    def programs(self, traits):
        return [("vf_trace_face.cl", packet_defines(self, traits))]

    def footprint(self, shape):
        """Per visible face: its pixels and cell steps (4 bytes each), on the device and read back."""
        return Footprint(per_face=16)

    def trace(self, frame) -> Work:
        nv = len(frame.visible)
        group = self.params["group"] or (16 if self.cached else frame.device.preferred_group_size())
        if self.cached:  # one table per work-item must fit in local memory
            entry = 8 + 2 * frame.mesh.host.precision.vec4_bytes   # key, tag, plane, gradient
            while group > 1 and group * self.cache_entries * entry > frame.device.local_mem_bytes:
                group //= 2
        defines = packet_defines(self, frame.traits)
        lanes = defines.get("VF_PACKET", 1)
        run = 1
        if lanes > 1:
            # a packet work-item takes a run of visible faces, enough for about PACKET_RAYS rays a lane (a
            # visible set is often smaller than a packet), in groups of the default size / VF_PACKET as trace_rays
            per_face = max(1.0, float(frame.frags.count) / max(nv, 1))
            run = max(1, int(lanes * PACKET_RAYS / per_face))
            if not self.params["group"]:
                group = max(1, group // lanes)
        # several launches for big frames: progress, and short launches for GPU watchdogs
        batch = self.params["batch"] or max(4096, -(-nv // 8))
        batch = -(-batch // run) * run
        kern = kernels.kernel(frame.program("vf_trace_face.cl", defines), "trace_faces")
        work_pix = frame.pooled("work_pix", 4 * nv)
        work_steps = frame.pooled("work_steps", 4 * nv)
        for start in range(0, nv, batch):
            m = min(batch, nv - start)
            items = -(-m // run)
            runs = (np.int32(run),) if lanes > 1 else ()
            frame.launch("traverse", kern, -(-items // group) * group, group, frame.cam_buf, *frame.mesh.args(),
                         *frame.tf.args(), frame.visible_buf, frame.bbox_buf, np.int32(start), np.int32(m), *runs,
                         *frame.frags.args(), work_pix, work_steps, frame.stats_buf, *self.cache_args(frame, group))
        frame.wait("traverse")
        extras = {"packet": lanes, "faces_per_item": run} if lanes > 1 else {"packet": 1}
        return Work("work-item (one visible face)", self.read_work(frame, work_steps, nv),
                    self.read_work(frame, work_pix, nv), frame.launches("traverse"), extras)
