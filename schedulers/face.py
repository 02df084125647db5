"""`face`: VFRay-GPU (seed §5.1) — one work-item per visible face; with the cache, VFRay-Cell-Face (§6.3)."""

from __future__ import annotations

import numpy as np

from vfray import kernels
from vfray.progress import wait_events
from vfray.render import summarize

from .base import SchedulerBase, register


@register
class FaceScheduler(SchedulerBase):
    """One work-item per visible face: it scan-converts its bounding box and casts every ray of its visible set.

    Seed §5.1 (Maximo et al. 2008).  Visible sets vary greatly in size, so the work per
    work-item is badly imbalanced; the face-buffer cache (`face_cache=hash`, one table per
    work-item in __local memory, flushed at each visible face) is VFRay-Cell-Face (§6.3).

    | parameter | default | meaning |
    |---|---|---|
    | batch | 0 (auto) | visible faces per launch (auto: all up to 4096, else an eighth; GPU watchdogs) |
    | group | 0 (auto) | work-group size (with the cache: group x cache_size tables must fit in local memory) |
    | face_cache | none | `hash`: per-work-item face-buffer cache |
    | cache_size | 256 | hash-table entries |
    """

    name = "face"
    PARAMS = {
        "batch": (int, 0, "visible faces per launch (0: auto)"),
        "group": (int, 0, "work-group size (0: auto)"),
    }

    def programs(self):
        return [("vf_trace_face.cl", self.cache_defines())]

    def trace(self, frame) -> dict:
        nv = len(frame.visible)
        group = self.params["group"] or (16 if self.cached else frame.device.preferred_group_size())
        if self.cached:  # one table per work-item must fit in local memory
            while group > 1 and group * self.cache_entries * 40 > frame.device.local_mem_bytes:
                group //= 2
        # several launches for big frames: progress, and short launches for GPU watchdogs
        batch = self.params["batch"] or max(4096, -(-nv // 8))
        kern = kernels.kernel(frame.program("vf_trace_face.cl", self.cache_defines()), "trace_faces")
        work_pix = frame.renderer.pooled("work_pix", 4 * nv)
        work_steps = frame.renderer.pooled("work_steps", 4 * nv)
        for start in range(0, nv, batch):
            m = min(batch, nv - start)
            frame.launch("traverse", kern, -(-m // group) * group, group, frame.cam_buf, *frame.mesh_args(),
                         *frame.tf_args(), frame.visible_buf, frame.bbox_buf, np.int32(start), np.int32(m),
                         *frame.frag_args(), work_pix, work_steps, frame.stats_buf, *self.cache_args(frame, group))
        wait_events("traverse", frame.launcher.events["traverse"])
        pix = self.read_work(frame, work_pix, nv)
        steps = self.read_work(frame, work_steps, nv)
        return {"cell_steps": int(steps.sum(dtype=np.int64)), "launches": frame.launcher.counts["traverse"],
                "work_unit": "work-item (one visible face)",
                "work_per_item": {"cell_steps": summarize(steps), "pixels": summarize(pix)},
                **self.cache_stats(frame)}
