"""`tile`: VFRay-Cell-Tile (seed §6.4) — visible faces grouped by screen tile into sets of similar size."""

from __future__ import annotations

import numpy as np

from vfray import kernels
from vfray.camera import project_pixels
from vfray.mesh import FACE_VERTS

from .base import Footprint, Param, SchedulerBase, Work, register
from .packets import PACKET_PARAM, packet_defines, packet_width


def _morton(i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Interleave the bits of tile coordinates so consecutive tiles stay close on screen."""
    out = np.zeros_like(i, dtype=np.int64)
    for b in range(16):
        out |= ((i >> b) & 1).astype(np.int64) << (2 * b)
        out |= ((j >> b) & 1).astype(np.int64) << (2 * b + 1)
    return out


def tile_sets(first_px: np.ndarray, face_count: np.ndarray, bbox: np.ndarray, width: int, height: int,
              tiles: int, n_sets: int):
    """Group visible faces into sets of similar pixel count (seed §6.4, Figure 2).

    Each face belongs to the R x R screen tile of its first vertex; faces are ordered by
    tile (Morton order) and the sequence is cut where the running pixel count crosses a
    multiple of total / n_sets.  A face whose visible set is larger than that target is
    first cut into bands of bounding-box rows (pixels assumed even over the rows), so one
    huge face cannot dominate a set.  Faces that cover no pixel are left out.
    Returns (entries, set_start): entries (n, 4) int32 rows (visible face, row0, row1, 0),
    set k = entries[set_start[k]:set_start[k+1]]."""
    live = np.flatnonzero(face_count > 0)
    R = max(1, int(tiles))
    px = np.nan_to_num(first_px[live], nan=0.0, posinf=0.0, neginf=0.0)
    ti = np.clip((px[:, 0] + 0.5) * R // max(width, 1), 0, R - 1).astype(np.int64)
    tj = np.clip((px[:, 1] + 0.5) * R // max(height, 1), 0, R - 1).astype(np.int64)
    order = live[np.argsort(_morton(ti, tj), kind="stable")]
    counts = face_count[order].astype(np.int64)
    total = int(counts.sum())
    n_sets = max(1, int(n_sets))
    if total == 0:
        return np.zeros((0, 4), np.int32), np.zeros(1, np.int32)
    target = max(1, total // n_sets)
    # row bands: a face of c pixels over h rows becomes ceil(c / target) bands (at most h)
    j0, j1 = bbox[order, 1].astype(np.int64), bbox[order, 3].astype(np.int64)
    h = np.maximum(j1 - j0, 1)
    nb = np.minimum(-(-counts // target), h)
    face = np.repeat(order, nb)
    k = np.arange(int(nb.sum())) - np.repeat(np.cumsum(nb) - nb, nb)
    nbr = np.repeat(nb, nb)
    hr, base = np.repeat(h, nb), np.repeat(j0, nb)
    r0, r1 = base + hr * k // nbr, base + hr * (k + 1) // nbr
    cnt = np.repeat(counts, nb) * (r1 - r0) // hr                 # pixels, estimated per band
    start_pos = np.cumsum(cnt) - cnt
    set_of = np.minimum(start_pos * n_sets // max(int(cnt.sum()), 1), n_sets - 1)
    set_start = np.searchsorted(set_of, np.arange(n_sets + 1), side="left").astype(np.int32)
    keep = np.r_[True, np.diff(set_start[:-1]) > 0]  # drop empty sets
    set_start = np.r_[set_start[:-1][keep], set_start[-1]].astype(np.int32)
    entries = np.stack([face, r0, r1, np.zeros_like(face)], axis=1).astype(np.int32)
    return entries, set_start


@register
class TileScheduler(SchedulerBase):
    """One work-group per tile set: visible faces grouped by the screen tile of their first vertex into sets of similar pixel count.

    Seed §6.4 (VFRay-Cell-Tile).  The group's work-items stride over each face's box in
    turn; with `face_cache=hash` the group shares one face-buffer cache in __local memory,
    kept across the whole set and flushed between sets."""  # noqa: E501 (the summary line is `--scheduler help` text)

    name = "tile"
    PARAMS = (
        Param("tiles", int, 0, "R: the screen is divided into R x R tiles (0: image width / 32)", metavar="R"),
        Param("sets", int, 0, "face sets = work-groups (0: R x R)", metavar="S"),
        Param("group", int, 0, "work-items per group (0: auto)", metavar="N"),
        Param("batch", int, 0, "sets per launch (0: auto: all up to 256, else an eighth; GPU watchdogs)", metavar="T"),
        PACKET_PARAM,
    )

    def programs(self, traits):
        return [("vf_trace_tile.cl", packet_defines(self, traits))]

    def footprint(self, shape):
        """Per visible face: its tile entry (16 bytes, host) and its place in a set list (4, both sides); fixed:
        the sets' starts and every work-item's pixels and cell steps (4 bytes each, both sides)."""
        R = self.params["tiles"] or max(1, shape.width // 32)
        n_sets = self.params["sets"] or max(1, R * R * shape.rows // max(shape.frame_height, 1))
        group = self.params["group"] or (32 if shape.is_cpu else 64)   # an upper bound with packets
        return Footprint(per_face=16 + 8, fixed=8 * (n_sets + 1) + 16 * n_sets * group)

    def trace(self, frame) -> Work:
        R = self.params["tiles"] or max(1, frame.width // 32)
        # R x R sets over the frame: a band (vfray.blocks) gets its share, so sets keep their size
        n_sets = self.params["sets"] or max(1, R * R * frame.height // frame.camera.frame_height)
        defines = packet_defines(self, frame.traits)
        lanes = defines.get("VF_PACKET", 1)
        # a packet work-item walks VF_PACKET rays at once: groups of the default size / VF_PACKET keep about as many
        # rays in flight per set as one-ray work-items do, and each work-item a long enough stride to fill its lanes
        group = self.params["group"] or max(1, (32 if frame.device.is_cpu else 64) // lanes)
        mesh = frame.mesh.host
        hf = frame.mesh.halffaces(frame.visible)
        first = mesh.tets[hf >> 2, FACE_VERTS[hf & 3, 0]]
        first_px = project_pixels(frame.camera, mesh.points[first])
        set_faces, set_start = tile_sets(first_px, frame.face_count, frame.bbox, frame.width, frame.height, R, n_sets)
        unit = f"work-group ({group} work-items, one tile set)"
        ns = len(set_start) - 1
        if ns <= 0:
            return Work.empty(unit)
        # pooled, so that the renderer's device bytes count the set lists as they count every frame buffer
        faces_buf = frame.pooled("tile_faces", set_faces.nbytes)
        start_buf = frame.pooled("tile_starts", set_start.nbytes)
        frame.upload("upload", faces_buf, set_faces)
        frame.upload("upload", start_buf, set_start)
        kern = kernels.kernel(frame.program("vf_trace_tile.cl", defines), "trace_sets")
        work_pix = frame.pooled("work_pix", 4 * ns * group)
        work_steps = frame.pooled("work_steps", 4 * ns * group)
        batch = self.params["batch"] or max(256, -(-ns // 8))
        for s0 in range(0, ns, batch):
            m = min(batch, ns - s0)
            frame.launch("traverse", kern, m * group, group, frame.cam_buf, *frame.mesh.args(), *frame.tf.args(),
                         frame.visible_buf, frame.bbox_buf, faces_buf, start_buf, np.int32(s0), *frame.frags.args(),
                         work_pix, work_steps, frame.stats_buf, *self.cache_args(frame))
        frame.wait("traverse")
        # work is written per (set, work-item): sum per group
        pix = self.read_work(frame, work_pix, ns * group).reshape(-1, group).sum(axis=1)
        steps = self.read_work(frame, work_steps, ns * group).reshape(-1, group).sum(axis=1)
        return Work(unit, steps, pix, frame.launches("traverse"),
                    {"tiles": R, "sets": ns, "packet": packet_width(self, frame.traits)})
