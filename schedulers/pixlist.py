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

CHUNK_PIXELS = 1 << 18  # bounding-box pixels per NumPy pass: at most that many pairs a pass (one bigger box aside)
CHUNK_ROWS = 1 << 14    # bounding-box rows per NumPy pass (about 260 bytes of float64 temporaries each)
TOL = 1e-5              # the slack's relative size, about 170 x 2^-24 (edge_coefficients)


def edge_coefficients(cam_struct, P: np.ndarray, box: np.ndarray, tol: float = TOL) -> np.ndarray:
    """(n, 3, 3): for each face and edge k (vertex k -> k+1) the coefficients (c, c_i, c_j) of the
    conservative edge test c + c_i i + c_j j >= 0 at pixel (i, j) of the band.

    P holds the faces' vertices in the device's frame (face_vertices), BOX their pixel boxes (i0, j0,
    i1, j1), exclusive ends, as int64.  The test is E_k >= -s_k, E_k the device's edge function
    (ray_esign, cl/vf_camera.h) computed exactly and s_k a bound on the device's rounding of it; in
    perspective both sides are scaled by the unnormalised ray direction's length, so no per-pixel
    normalisation is needed."""
    s = np.asarray(cam_struct).reshape(-1)[0]
    o = s["origin"][:3].astype(np.float64)
    r, u, f = (s[k][:3].astype(np.float64) for k in ("right", "up", "forward"))
    sx, sy = float(s["scale"][0]), float(s["scale"][1])
    W, row0, H = int(s["size"][0]), int(s["size"][2]), int(s["size"][3])
    # the pixel centre's image-plane offsets (cam_ray) are affine in the pixel: xs = kx i + x0, ys = ky j + y0
    kx, x0 = 2 * sx / W, sx * (1.0 / W - 1.0)
    ky, y0 = -2 * sy / H, sy * (1.0 - (2 * row0 + 1) / H)
    xc = kx * np.stack([box[:, 0], box[:, 2] - 1], 1) + x0          # (n, 2): the box's corner pixels
    yc = ky * np.stack([box[:, 1], box[:, 3] - 1], 1) + y0
    q = P - o                                                         # (n, 3 vertices, 3)
    qx, qy, qz = q[:, :, 0], q[:, :, 1], q[:, :, 2]                   # (n, 3) each
    Q = np.sqrt(qx * qx + qy * qy + qz * qz)
    nxt = [1, 2, 0]                                                   # edge k runs from vertex k to nxt[k]
    if s["scale"][3] == 0:
        # Orthographic: the ray at (xs, ys) sees vertex v at (X_v - xs, Y_v - ys), so
        # E = (X_a - xs)(Y_b - ys) - (Y_a - ys)(X_b - xs) = C + A xs + B ys.
        X, Y = qx * r[0] + qy * r[1] + qz * r[2], qx * u[0] + qy * u[1] + qz * u[2]
        Xb, Yb = X[:, nxt], Y[:, nxt]
        C, A, B = X * Yb - Y * Xb, Y - Yb, Xb - X
        # rho: the vertex's largest distance from a ray of the box (at a corner: the distance is convex)
        dx = np.maximum(np.abs(X - xc[:, :1]), np.abs(X - xc[:, 1:]))
        dy = np.maximum(np.abs(Y - yc[:, :1]), np.abs(Y - yc[:, 1:]))
        rho = np.sqrt(dx * dx + dy * dy)
        # the device rounds each projected coordinate (cam_project, then minus the ray's xs, ys) within a few
        # float32 epsilons of |P - origin| + |xs| + |ys|
        Q = Q + sx + sy
        dscale = 1.0
    else:
        # Perspective: the ray frame (u, v, -d) is orthonormal, so E = (q_a x q_b) . (u x v) = -(q_a x q_b) . d,
        # d = d' / |d'|, d' = f + xs r + ys u: E |d'| = C + A xs + B ys, a sign test without normalising.
        bx, by, bz = qx[:, nxt], qy[:, nxt], qz[:, nxt]
        n = (qy * bz - qz * by, qz * bx - qx * bz, qx * by - qy * bx)  # q_a x q_b
        C, A, B = (-(n[0] * w[0] + n[1] * w[1] + n[2] * w[2]) for w in (f, r, u))
        # d' and the vertices' distances from the rays at the box's corners: |d'| is convex in (xs, ys), so its
        # largest value over the box is at a corner, and so is |q x d'|'s; |d'| >= d' . f / |f| over the frame
        dmin = (f @ f - sx * abs(f @ r) - sy * abs(f @ u)) / np.linalg.norm(f)
        dscale, rho = np.zeros((len(P), 1)), np.zeros_like(Q)
        for xs in (xc[:, :1], xc[:, 1:]):
            for ys in (yc[:, :1], yc[:, 1:]):
                d = [f[k] + xs * r[k] + ys * u[k] for k in range(3)]  # (n, 1) each
                dscale = np.maximum(dscale, np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]))
                cx, cy, cz = qy * d[2] - qz * d[1], qz * d[0] - qx * d[2], qx * d[1] - qy * d[0]
                rho = np.maximum(rho, cx * cx + cy * cy + cz * cz)
        rho = np.sqrt(rho) / dmin                                     # rho = |q x d| <= |q x d'| / dmin
    # The device's projected coordinates differ from exact ones by delta_v <= c eps32 Q_v (c about 5
    # orthographic, 20 perspective: the ray frame's own rounding), so its edge function differs by at most
    # sqrt(2) (delta_a rho_b + delta_b rho_a) + 2 delta_a delta_b: the slack bounds that with tol = 170 eps32,
    # a margin of about six.  The tol^2 term also dominates the float64 rounding of the affine form (its
    # terms are of size Q^2), so a ray the device takes is never lost (tests/test_pixlist.py: rays through
    # vertices and along edges).
    Qb, rb = Q[:, nxt], rho[:, nxt]
    slack = tol * (Q * rb + Qb * rho + tol * Q * Qb) * dscale
    return np.stack([C + slack + A * x0 + B * y0, A * kx, B * ky], 2)


def face_vertices(frame) -> np.ndarray:
    """(nv, 3, 3) float64 vertices of each visible face, outward order, in the device's centred frame."""
    hf = frame.mesh.halffaces(frame.visible)
    ids = np.take_along_axis(frame.mesh.host.tets[hf >> 2], FACE_VERTS[hf & 3], axis=1)
    return frame.mesh.centred_points()[ids]


def host_visible_sets(cam_struct, P: np.ndarray, bbox: np.ndarray, face_count: np.ndarray, tol: float = TOL):
    """Yield (n, 2) int32 (visible-face index, pixel) pairs of every visible set, face by face, row by row, in chunks.

    CAM_STRUCT is the device camera (CAMERA_DTYPE), P the faces' vertices in its frame
    (face_vertices), BBOX their pixel boxes and FACE_COUNT the device scan's visible-set
    sizes (faces with none are skipped).  The three edge functions are affine in the pixel
    (edge_coefficients), so each box row's covered pixels are one span, found from the
    three edges' crossings in float64: the work is per box row and per listed pair, not per
    box pixel.  The test is conservative (E >= -slack, a bound of the device's rounding):
    the device repeats the exact test on each listed ray and skips the few extra ones
    (`rejected`), so the host never decides coverage and no ray can be lost to host/device
    rounding differences."""
    s = np.asarray(cam_struct).reshape(-1)[0]
    W = int(s["size"][0])
    box = np.asarray(bbox).astype(np.int64)
    bw = np.maximum(box[:, 2] - box[:, 0], 0)
    bh = np.maximum(box[:, 3] - box[:, 1], 0)
    bh[(np.asarray(face_count) == 0) | (bw == 0)] = 0                 # the device scan found nothing there
    cum_px, cum_rows = np.cumsum(bw * bh), np.cumsum(bh)
    nv = len(P)
    a = 0
    while a < nv:
        b = min(int(np.searchsorted(cum_px, (cum_px[a - 1] if a else 0) + CHUNK_PIXELS, side="right")),
                int(np.searchsorted(cum_rows, (cum_rows[a - 1] if a else 0) + CHUNK_ROWS, side="right")))
        b = min(max(b, a + 1), nv)
        h = bh[a:b]
        rows = int(h.sum())
        if rows:
            live = np.flatnonzero(h)
            coef = edge_coefficients(cam_struct, P[a:b][live], box[a:b][live], tol)
            hl = h[live]
            fr = np.repeat(np.arange(len(live)), hl)                  # each box row's face (in `live`)
            j = box[a + live, 1][fr] + (np.arange(rows) - np.repeat(np.cumsum(hl) - hl, hl))
            cf = coef[fr]                                             # (rows, 3 edges, 3)
            lo = box[a + live, 0][fr].astype(np.float64)
            hi = box[a + live, 2][fr] - 1.0
            with np.errstate(divide="ignore", invalid="ignore"):
                for k in range(3):                                    # edge k on this row: c_i i + beta >= 0
                    beta = cf[:, k, 0] + cf[:, k, 2] * j
                    ci = cf[:, k, 1]
                    cross = -beta / ci                                # where the edge's half-plane begins
                    lo = np.maximum(lo, np.where(ci > 0, cross, -np.inf))
                    hi = np.minimum(hi, np.where(ci < 0, cross, np.inf))
                    # an edge parallel to the rows: its row is all inside or all outside
                    hi[(ci == 0) & (beta < 0)] = -np.inf
            lo, hi = np.ceil(lo), np.floor(hi)
            L = hi - lo + 1
            keep = L > 0
            L, lo, j, fr = L[keep].astype(np.int64), lo[keep].astype(np.int64), j[keep], fr[keep]
            n = int(L.sum())
            off = np.cumsum(L) - L
            pairs = np.empty((n, 2), np.int32)
            pairs[:, 0] = np.repeat((a + live)[fr], L)
            pairs[:, 1] = np.repeat(j * W + lo - off, L) + np.arange(n)
            yield pairs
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
        """Per fragment: its cell steps read back list by list and joined at the end (4 bytes each, twice, for a
        moment; a listed ray the device rejects counts as one); per visible face: its vertices in float64 (72);
        fixed: the double-buffered device lists of t rays (12 bytes a ray each) and one pass of the host
        scan: CHUNK_ROWS box rows (about 260 bytes each in float64 temporaries) and the pairs of CHUNK_PIXELS
        box pixels at most (8 bytes each, and 24 of integer temporaries)."""
        t = self.params["batch"] or ((1 << 16) if shape.is_cpu else 2048 * shape.compute_units)
        return Footprint(per_fragment=8, per_face=72, fixed=2 * 12 * t + 260 * CHUNK_ROWS + 32 * CHUNK_PIXELS)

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
                    pairs = next(gen)
                except StopIteration:
                    done = True
                    break
                if len(pairs):
                    pending.append(pairs)
                    pending_n += len(pairs)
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
        work_host.clear()   # the joined copy alone from here
        # one pixel per work unit: a read-only view, no array of ones as long as the frame's rays
        return Work("work-item (one ray)", work, np.broadcast_to(np.int32(1), work.shape), k,
                    {"pixlist_size": t, "packet": packet_width(self, frame.traits), "host_s": host_s, "device_s": busy,
                     "wall_s": wall, "host_hidden_s": hidden,
                     "overlap": hidden / host_s if host_s > 0 else 0.0})
