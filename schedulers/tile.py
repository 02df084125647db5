"""`tile`: VFRay-Cell-Tile (seed §6.4) — visible faces grouped by screen tile into sets of similar size."""

from __future__ import annotations

import numpy as np

from vfray import kernels
from vfray.camera import project_pixels
from vfray.progress import wait_events
from vfray.render import summarize

from .base import SchedulerBase, register

FACE_FIRST = np.array([1, 0, 0, 0])  # local index of the first vertex of face g (vfray.mesh.FACE_VERTS[:, 0])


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
    kept across the whole set and flushed between sets.

    | parameter | default | meaning |
    |---|---|---|
    | tiles | 0 (auto: W/32) | R: the screen is divided into R x R tiles |
    | sets | 0 (auto: R x R) | number of face sets (work-groups) |
    | group | 0 (auto) | work-items per group |
    | batch | 0 (auto) | sets per launch (auto: all up to 256, else an eighth; GPU watchdogs) |
    | face_cache | none | `hash`: cache shared by the group, kept across the set |
    | cache_size | 256 | hash-table entries |
    """

    name = "tile"
    PARAMS = {
        "tiles": (int, 0, "R: R x R screen tiles (0: image width / 32)"),
        "sets": (int, 0, "face sets = work-groups (0: R x R)"),
        "group": (int, 0, "work-items per group (0: auto)"),
        "batch": (int, 0, "sets per launch (0: auto)"),
    }

    def programs(self):
        return [("vf_trace_tile.cl", self.cache_defines())]

    def trace(self, frame) -> dict:
        r = frame.renderer
        R = self.params["tiles"] or max(1, frame.width // 32)
        n_sets = self.params["sets"] or R * R
        group = self.params["group"] or (32 if frame.device.is_cpu else 64)
        tets = r.mesh.tets
        hf = frame.visible
        first = tets[hf >> 2, FACE_FIRST[hf & 3]]
        first_px = project_pixels(frame.camera, r.mesh.points[first])
        set_faces, set_start = tile_sets(first_px, frame.face_count, frame.bbox, frame.width, frame.height, R, n_sets)
        ns = len(set_start) - 1
        if ns <= 0:
            return self.empty_stats()
        faces_buf = frame.buffer(set_faces.nbytes, set_faces)
        start_buf = frame.buffer(set_start.nbytes, set_start)
        kern = kernels.kernel(frame.program("vf_trace_tile.cl", self.cache_defines()), "trace_sets")
        work_pix = r.pooled("work_pix", 4 * ns * group)
        work_steps = r.pooled("work_steps", 4 * ns * group)
        batch = self.params["batch"] or max(256, -(-ns // 8))
        for s0 in range(0, ns, batch):
            m = min(batch, ns - s0)
            frame.launch("traverse", kern, m * group, group, frame.cam_buf, *frame.mesh_args(), *frame.tf_args(),
                         frame.visible_buf, frame.bbox_buf, faces_buf, start_buf, np.int32(s0), *frame.frag_args(),
                         work_pix, work_steps, frame.stats_buf, *self.cache_args(frame), wait_for=None)
        wait_events("traverse", frame.launcher.events["traverse"])
        # work is written per (set, work-item): sum per group
        pix = self.read_work(frame, work_pix, ns * group).reshape(-1, group).sum(axis=1)
        steps = self.read_work(frame, work_steps, ns * group).reshape(-1, group).sum(axis=1)
        return {"cell_steps": int(steps.sum(dtype=np.int64)), "launches": frame.launcher.counts["traverse"],
                "work_unit": f"work-group ({group} work-items, one tile set)", "tiles": R, "sets": ns,
                "work_per_item": {"cell_steps": summarize(steps), "pixels": summarize(pix)},
                **self.cache_stats(frame)}
