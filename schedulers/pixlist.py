"""`pixlist`: VFRay-CPU-GPU (seed §5.2) — the host scan-converts visible faces into pixLists,
overlapped with the device."""

from __future__ import annotations

import time

import numpy as np

from vfray import progress
from vfray.mesh import FACE_VERTS
from vfray.progress import Progress

from .base import Footprint, Param, SchedulerBase, Work, register
from .packets import PACKET_PARAM, packet_width, trace_defines
from .ray import launch_ray_list

CHUNK_PIXELS = 1 << 19  # bounding-box pixels scan-converted per NumPy pass


def face_vertices(frame) -> np.ndarray:
    """(nv, 3, 3) float64 vertices of each visible face, outward order, in the device's centred frame."""
    hf = frame.mesh.halffaces(frame.visible)
    ids = np.take_along_axis(frame.mesh.host.tets[hf >> 2], FACE_VERTS[hf & 3], axis=1)
    return frame.mesh.centred_points()[ids]


def host_visible_sets(cam_struct, P: np.ndarray, bbox: np.ndarray, face_count: np.ndarray, tol: float = 1e-5):
    """Yield (visible-face index, pixel) int32 pairs of every visible set, face by face, in chunks.

    CAM_STRUCT is the device camera (CAMERA_DTYPE), P the faces' vertices in its frame
    (face_vertices), BBOX their pixel boxes and FACE_COUNT the device scan's visible-set
    sizes (faces with none are skipped).  Vectorised NumPy in float64 over every pixel of
    a run of bounding boxes.  The test is conservative (edge functions >= -tol * their
    magnitude): the device repeats the exact test on each listed ray and skips the few
    extra ones (`rejected`), so the host never decides coverage and no ray can be lost to
    host/device rounding differences."""
    s = np.asarray(cam_struct).reshape(-1)[0]
    origin = s["origin"][:3].astype(np.float64)
    r, u, f = (s[k][:3].astype(np.float64) for k in ("right", "up", "forward"))
    sx, sy = float(s["scale"][0]), float(s["scale"][1])
    perspective = s["scale"][3] != 0
    W, row0, H = int(s["size"][0]), int(s["size"][2]), int(s["size"][3])  # a band of a W x H frame
    box = np.asarray(bbox).astype(np.int64)
    bw = np.maximum(box[:, 2] - box[:, 0], 0)
    area = bw * np.maximum(box[:, 3] - box[:, 1], 0)
    area[np.asarray(face_count) == 0] = 0                           # the device scan found nothing there
    cum = np.cumsum(area)
    nv = len(P)
    a = 0
    while a < nv:
        b = int(np.searchsorted(cum, (cum[a - 1] if a else 0) + CHUNK_PIXELS, side="right"))
        b = min(max(b, a + 1), nv)
        ar = area[a:b]
        total = int(ar.sum())
        if total:
            face = np.repeat(np.arange(a, b), ar)
            starts = np.repeat(np.cumsum(ar) - ar, ar)
            local = np.arange(total) - starts
            i = box[face, 0] + local % bw[face]
            j = box[face, 1] + local // bw[face]
            x = (2 * i + 1) / W - 1.0
            y = 1.0 - (2 * (j + row0) + 1) / H
            if perspective:
                d = f + (x * sx)[:, None] * r + (y * sy)[:, None] * u
                d /= np.linalg.norm(d, axis=1, keepdims=True)
                o = origin[None, :]
                uu = r[None, :] - (d @ r)[:, None] * d
                uu /= np.linalg.norm(uu, axis=1, keepdims=True)
                vv = np.cross(uu, d)
            else:
                o = origin + (x * sx)[:, None] * r + (y * sy)[:, None] * u
                uu, vv = r[None, :], u[None, :]
            q = P[face] - o[:, None, :]                       # (n, 3 vertices, 3)
            px = np.einsum("nvk,nk->nv", q, np.broadcast_to(uu, (total, 3)))
            py = np.einsum("nvk,nk->nv", q, np.broadcast_to(vv, (total, 3)))
            ok = np.ones(total, bool)
            qn = np.linalg.norm(q, axis=2)                    # distance of each vertex from the ray origin
            for k in range(3):                                # the three edges (a->b, b->c, c->a)
                ax, ay, bx, by = px[:, k], py[:, k], px[:, (k + 1) % 3], py[:, (k + 1) % 3]
                e = ax * by - ay * bx
                # slack scaled by |a||b| (not by the products, which vanish when the edge's
                # line passes through the ray and would make the test exact, i.e. wrong)
                ok &= e >= -tol * (qn[:, k] * qn[:, (k + 1) % 3] + 1e-300)
            yield face[ok].astype(np.int32), (j[ok] * W + i[ok]).astype(np.int32)
        a = b


@register
class PixListScheduler(SchedulerBase):
    """The host scan-converts visible faces into pixLists of at least t rays; one work-item casts one ray.

    Seed §5.2 (VFRay-CPU-GPU).  Lists are double-buffered on the device and copied and
    launched without blocking, so the host builds list k+1 while the device renders list k;
    the stats report how much host time that hid.  With `face_cache=hash` the work-group
    shares a face-buffer cache tagged by visible face (VFRay-Cell-Pixel, §6.2)."""

    name = "pixlist"
    PARAMS = (
        Param("batch", int, 0, "t: rays per pixList = work-items per launch (0: from the device: CPU 2^16, GPU 2048 "
              "per compute unit)", metavar="T"),
        Param("group", int, 0, "work-group size (0: device default)", metavar="N"),
        PACKET_PARAM,
    )

    def programs(self, traits):
        return [("vf_trace.cl", trace_defines(self, traits))]

    def footprint(self, shape):
        """Per fragment: its cell steps read back (4 bytes); per visible face: its vertices in float64 (72);
        fixed: the double-buffered device lists of t rays (12 bytes a ray each) and the host scan of
        CHUNK_PIXELS box pixels at a time (about 200 bytes each in float64 temporaries)."""
        t = self.params["batch"] or ((1 << 16) if shape.is_cpu else 2048 * shape.compute_units)
        return Footprint(per_fragment=4, per_face=72, fixed=2 * 12 * t + 200 * CHUNK_PIXELS)

    def trace(self, frame) -> Work:
        dev = frame.device
        group = self.params["group"] or dev.preferred_group_size()
        t = self.params["batch"] or ((1 << 16) if dev.is_cpu else 2048 * dev.compute_units)
        t = max(group, -(-t // group) * group)
        lists = [frame.pooled(f"pixlist{k}", 8 * t) for k in (0, 1)]        # double-buffered device lists
        works = [frame.pooled(f"pixwork{k}", 4 * t) for k in (0, 1)]
        keep = [None, None]
        work_host, work_events = [], []
        t_wall = time.perf_counter()
        host_s = 0.0
        pending, pending_n, k = [], 0, 0
        gen = host_visible_sets(frame.cam_struct, face_vertices(frame), frame.bbox, frame.face_count)
        host_s += time.perf_counter() - t_wall
        bar = Progress("traverse (pixLists)", -(-frame.frags.count // t), enabled=False if progress.QUIET else None)
        done = False
        while not done or pending_n:
            h0 = time.perf_counter()
            while pending_n < t and not done:              # (3) build the next pixList
                try:
                    fc, pc = next(gen)
                except StopIteration:
                    done = True
                    break
                if fc.size:
                    pending.append(np.stack([fc, pc], axis=1))
                    pending_n += fc.size
            if not pending_n:
                host_s += time.perf_counter() - h0
                break
            allp = np.concatenate(pending) if len(pending) > 1 else pending[0]
            lst, rest = np.ascontiguousarray(allp[:t]), allp[t:]   # surplus carried to the next list
            pending, pending_n = ([rest] if rest.size else []), len(rest)
            host_s += time.perf_counter() - h0
            slot = k % 2
            keep[slot] = lst                                # alive until its copy has run
            # (1) copy the list, (2) launch; the in-order queue keeps list k-2's kernel ahead of this copy
            ev_copy = frame.upload("upload", lists[slot], lst)
            ev = launch_ray_list(self, frame, lists[slot], 0, len(lst), works[slot], group=group, wait_for=[ev_copy])
            wh = np.empty(len(lst), np.int32)
            work_events.append(frame.read("readback", wh, works[slot], is_blocking=False, wait_for=[ev]))
            work_host.append(wh)
            k += 1
            bar.update(k)
        for ev in work_events:
            ev.wait()
        bar.close()
        wall = time.perf_counter() - t_wall
        busy = frame.busy_seconds("traverse")
        work = np.concatenate(work_host) if work_host else np.zeros(0, np.int32)
        exposed = max(0.0, wall - busy)
        hidden = min(host_s, max(0.0, host_s - exposed))
        return Work("work-item (one ray)", work, np.ones(len(work), np.int32), k,
                    {"pixlist_size": t, "packet": packet_width(self, frame.traits), "host_s": host_s, "device_s": busy,
                     "wall_s": wall, "host_hidden_s": hidden,
                     "overlap": hidden / host_s if host_s > 0 else 0.0})
