"""`ray`: one work-item per ray of every visible set, the list built on the device."""

from __future__ import annotations

import numpy as np

from vfray import kernels
from vfray.render import summarize

from .base import SchedulerBase, register


def local_cache_args(sched, frame, groups: int = 1):
    """__local face-buffer cache arguments (key, tag, plane, grad) for `groups` tables."""
    import pyopencl as cl

    e = sched.cache_entries * groups
    need = e * (4 + 4 + 16 + 16)
    if need > frame.device.local_mem_bytes:
        from vfray.errors import DeviceError

        raise DeviceError(f"face-buffer cache needs {need} bytes of local memory, the device has "
                          f"{frame.device.local_mem_bytes}", "lower cache_size or the work-group size")
    return (cl.LocalMemory(4 * e), cl.LocalMemory(4 * e), cl.LocalMemory(16 * e), cl.LocalMemory(16 * e))


def launch_ray_list(sched, frame, pairs_buf, n: int, work_buf, *, batch: int, group: int, label="traverse",
                    base: int = 0, wait_for=None):
    """Launch trace_rays over pairs[base : base+n] in launches of at most `batch` rays; returns the events."""
    prog = frame.program("vf_trace.cl", sched.cache_defines())
    kern = kernels.kernel(prog, "trace_rays")
    extra = ()
    if sched.cached:
        extra = local_cache_args(sched, frame) + (sched.cache_stats_buf,)
    events = []
    for start in range(0, n, batch):
        m = min(batch, n - start)
        gs = -(-m // group) * group
        ev = frame.launch(label, kern, gs, group, frame.cam_buf, *frame.mesh_args(), *frame.tf_args(),
                          frame.visible_buf, pairs_buf, np.int32(base + start), np.int32(m), *frame.frag_args(),
                          work_buf, frame.stats_buf, *extra, wait_for=wait_for)
        events.append(ev)
    return events


class RayListMixin:
    def _setup_cache_stats(self, frame):
        self.cache_stats_buf = frame.buffer(8, np.zeros(2, np.int32)) if self.cached else None

    def _cache_stats(self) -> dict:
        if not self.cached:
            return {}
        import pyopencl as cl

        hm = np.empty(2, np.int32)
        cl.enqueue_copy(self.frame_queue, hm, self.cache_stats_buf, is_blocking=True)
        total = int(hm[0]) + int(hm[1])
        return {"cache_hits": int(hm[0]), "cache_misses": int(hm[1]),
                "cache_hit_rate": hm[0] / total if total else 0.0}


@register
class RayScheduler(RayListMixin, SchedulerBase):
    """One work-item per ray of every visible face's visible set (device-built list; the foundation's distribution).

    | parameter | default | meaning |
    |---|---|---|
    | batch | 0 (auto) | rays per launch: short launches keep GPU watchdogs happy |
    | group | 0 (auto) | work-group size |
    | face_cache | none | `hash`: a face-buffer cache shared by the work-group, tagged per visible face |
    | cache_size | 64 | hash-table entries |
    """

    name = "ray"
    PARAMS = {
        "batch": (int, 0, "rays per launch (0: auto, about 2^20)"),
        "group": (int, 0, "work-group size (0: device default)"),
    }

    def programs(self):
        return [("vf_trace.cl", self.cache_defines())]

    def trace(self, frame) -> dict:
        nv = len(frame.visible)
        n = frame.n_frags
        group = self.params["group"] or frame.device.preferred_group_size()
        batch = self.params["batch"] or (1 << 20)
        batch = max(group, batch // group * group)
        face_off = np.zeros(nv, np.int32)
        np.cumsum(frame.face_count[:-1], out=face_off[1:])
        off_buf = frame.buffer(face_off.nbytes, face_off)
        pairs_buf = frame.renderer.pooled("pairs", 8 * n)
        work_buf = frame.renderer.pooled("work", 4 * n)
        self._setup_cache_stats(frame)
        self.frame_queue = frame.renderer.queue
        prog = frame.program("vf_render.cl")
        frame.launch("scan_emit", kernels.kernel(prog, "scan_emit"), -(-nv // 16) * 16, 16, frame.cam_buf,
                     frame.renderer.points_buf, frame.renderer.tets_buf, frame.visible_buf, frame.bbox_buf,
                     np.int32(nv), off_buf, pairs_buf)
        launch_ray_list(self, frame, pairs_buf, n, work_buf, batch=batch, group=group)
        import pyopencl as cl

        work = np.empty(n, np.int32)
        cl.enqueue_copy(frame.renderer.queue, work, work_buf, is_blocking=True)
        out = {"cell_steps": int(work.sum(dtype=np.int64)), "launches": frame.launcher.counts["traverse"],
               "work_per_item": {"cell_steps": summarize(work), "pixels": summarize(np.ones(1))}}
        out.update(self._cache_stats())
        return out
