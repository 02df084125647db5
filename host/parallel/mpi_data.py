"""`mpiexec -n N vfray render … --distribute data`: for meshes that fit on no single device.

Rank 0 reads and prepares the mesh, cuts its tets into N spatially compact parts (recursive coordinate
bisection of the tet centroids) and sends each rank its part alone, so no other rank ever holds the whole
mesh. A part keeps the prepared mesh's device coordinates (one global centring shift: a vertex on a seam
between parts has bitwise the same coordinates on both sides, so the exact edge tests agree there) and the
global bounds (the same depths in every rank). Each rank renders its part as a non-convex mesh of its own:
every ray's visit through the part is a fragment (entry depth, premultiplied colour, opacity). Parts are
disjoint sets of cells, so fragments of different ranks never overlap in depth, and compositing all of a
pixel's fragments in depth order is the one-process integral (ordered compositing of convex bricks could
not promise that for non-convex parts). A rank sends each image block's fragments to the rank owning the
block (block b: rank b mod N), which composites it and sends the finished rows to rank 0, which writes.
"""

from __future__ import annotations

import collections
import time

import numpy as np

from ..errors import UsageError
from .distribute import blocks_of, merge_frame_stats
from .mpi import CONTROL, STATS, TIMEOUT, _fault, _message, _received, fail, receive
from .runner import FrameArgs, Runner

FRAGS, ROWS = 11, 12   # message tags (vfray.parallel.mpi uses 1..6)


def bisect(centroids: np.ndarray, parts: int) -> np.ndarray:
    """(m,) part of each tet: recursive coordinate bisection of CENTROIDS (m, 3) into PARTS parts of equal
    counts (±1), each cut across the longest side of its box (no loop over tets)."""
    owner = np.zeros(len(centroids), np.int64)

    def split(idx: np.ndarray, first: int, n: int) -> None:
        if n == 1 or not len(idx):
            owner[idx] = first
            return
        left = n // 2
        pts = centroids[idx]
        axis = int(np.argmax(np.ptp(pts, axis=0))) if len(idx) else 0
        order = idx[np.argsort(pts[:, axis], kind="stable")]
        cut = len(order) * left // n
        split(order[:cut], first, left)
        split(order[cut:], first + left, n - left)

    split(np.arange(len(centroids)), 0, parts)
    return owner


def part_of(tm, sel: np.ndarray):
    """The TetMesh of the tets SEL of TM (a prepared TetMesh): the same device coordinates, shift and bounds,
    its own adjacency (a face whose neighbour is in another part is on this part's boundary)."""
    from ..mesh import TetMesh

    tets_g = np.asarray(tm.tets, np.int64)[sel]
    used = np.unique(tets_g)
    remap = np.full(len(tm.points), -1, np.int64)
    remap[used] = np.arange(len(used))
    local = np.full(len(tm.tets), -1, np.int64)
    local[sel] = np.arange(len(sel))
    nbr_g = np.asarray(tm.nbr, np.int64)[sel]
    other = np.where(nbr_g >= 0, local[np.maximum(nbr_g, 0) // 4], -1)
    nbr = np.where(other >= 0, other * 4 + nbr_g % 4, -1)
    boundary = np.flatnonzero(nbr.ravel() < 0).astype(np.int32)
    counts = {**tm.counts, "points": len(used), "tets": len(sel), "boundary_faces": len(boundary),
              "faces": int((4 * len(sel) + len(boundary)) // 2)}
    return TetMesh(points=np.ascontiguousarray(tm.points[used]), tets=np.ascontiguousarray(remap[tets_g], np.int32),
                   nbr=np.ascontiguousarray(nbr, np.int32), boundary=boundary, scalar_name=tm.scalar_name,
                   scalar_range=tm.scalar_range, bounds=tm.bounds, counts=counts, source=tm.source, shift=tm.shift,
                   centred=np.ascontiguousarray(tm.centred[used]), positions=np.ascontiguousarray(tm.positions[used]),
                   precision=tm.precision,
                   cell_scalar=None if tm.cell_scalar is None else np.ascontiguousarray(tm.cell_scalar[sel]),
                   point_ids=None if tm.point_ids is None else tm.point_ids[used])


def scatter(comm, tm):
    """Rank 0: TM cut into comm.size parts, each sent to its rank; returns part 0. Other ranks: their part."""
    if comm.rank == 0:
        p = np.asarray(tm.positions, np.float64)[np.asarray(tm.tets, np.int64)].mean(axis=1)
        owner = bisect(p, comm.size)
        parts = [part_of(tm, np.flatnonzero(owner == r)) for r in range(comm.size)]
        for r in range(1, comm.size):
            comm.send(parts[r], dest=r, tag=FRAGS)
        return parts[0]
    return comm.recv(source=0, tag=FRAGS)


def read_fragments(pipe, plan, band) -> tuple:
    """A band's fragments read back instead of composited (the traversal has written them): per pixel its
    count and offset, per fragment colour and opacity, depth and face; with a surface its colour per pixel."""
    f = band.scan.frags
    npix = plan.camera.width * band.rows
    launcher = band.launcher
    count, off, fill = (np.empty(npix, np.int32) for _ in range(3))
    for host, buf in ((count, f.pix_count), (off, f.pix_off), (fill, f.pix_fill)):
        launcher.read("readback", host, buf)
    n = f.count
    prec = pipe.precision
    c = np.empty((n, 4), prec.dtype)
    z = np.empty(n, prec.dtype)
    k = np.empty(n, np.int32)
    if n:
        launcher.read("readback", c, f.color)
        launcher.read("readback", z, f.depth)
        launcher.read("readback", k, f.face)
    surf = None
    if band.surf_c is not None:
        surf = np.empty((npix, 4), prec.dtype)
        launcher.read("readback", surf, band.surf_c)
    band.device_s, band.launches = launcher.device_seconds(), collections.Counter(launcher.counts)
    band.launcher = None
    # the slots a ray filled (a pixel's count less any it lost: counted in the stats as untraced)
    slot = np.arange(n) - np.repeat(off, count) if n else np.zeros(0, np.int64)
    keep = slot < np.repeat(np.minimum(fill, count), count)
    pix = np.repeat(np.arange(npix), count)[keep]
    return (pix, z[keep], k[keep], c[keep]), surf


def composite(pieces: list, npix: int, surf) -> tuple[np.ndarray, int]:
    """((npix, 4) float64, the pixels with a fragment): the fragments of every rank of a block (PIECES:
    (rank, (pixel, depth, face, rgba))) sorted by depth per pixel (ties by rank, then face) and composited
    front to back, alpha summed as the composite kernel sums it; SURF (npix, 4) or None: the surface's
    colour behind."""
    pix = np.concatenate([p[1][0] for p in pieces])
    z = np.concatenate([p[1][1] for p in pieces]).astype(np.float64)
    k = np.concatenate([p[1][2] for p in pieces])
    rank = np.concatenate([np.full(len(p[1][0]), p[0]) for p in pieces])
    col = np.concatenate([p[1][3] for p in pieces]).astype(np.float64)
    order = np.lexsort((k, rank, z, pix))
    pix, col = pix[order], col[order]
    # T before each fragment: the product of (1 - alpha) of the pixel's earlier ones, from log sums (an opaque
    # fragment's 1 - alpha clipped at 1e-300: what follows it contributes nothing either way)
    lg = np.log(np.maximum(1.0 - col[:, 3], 1e-300))
    cs = np.cumsum(lg)
    first = np.r_[True, pix[1:] != pix[:-1]] if len(pix) else np.zeros(0, bool)
    start = np.maximum.accumulate(np.where(first, np.arange(len(pix)), 0)) if len(pix) else np.zeros(0, np.int64)
    before = (cs - lg) - (cs[start] - lg[start])
    T = np.exp(before)
    out = np.zeros((npix, 4))
    for ch in range(4):
        out[:, ch] = np.bincount(pix, weights=T * col[:, ch], minlength=npix)
    if surf is not None:
        total = np.bincount(pix, weights=lg, minlength=npix)
        rest = np.exp(total) * (surf[:, 3] > 0)
        out[:, :3] += rest[:, None] * surf[:, :3]
        out[:, 3] += rest
    return out, int(first.sum())


class _BlockSink:
    """A rank's bands gathered block by block; a block whose rows are all in goes to its owner (kept here
    when that is this rank, with this rank's surface colours)."""

    def __init__(self, comm, blocks, width: int):
        self.comm, self.blocks, self.width, self.step = comm, blocks, width, blocks[0][1]
        self.pieces = {b: [] for b in range(len(blocks))}
        self.left = {b: rows for b, (_r, rows) in enumerate(blocks)}
        self.mine = {b: [] for b in range(len(blocks)) if b % comm.size == comm.rank}
        self.surf: dict = {}
        self.sends: list = []

    def __call__(self, r0, got, extra=None):
        (pix, z, k, col), surf, rows = got
        b = r0 // self.step
        self.pieces[b].append(((pix + (r0 - self.blocks[b][0]) * self.width), z, k, col, surf))
        self.left[b] -= rows
        if self.left[b]:
            return
        parts = self.pieces.pop(b)
        frags = tuple(np.concatenate([q[i] for q in parts]) for i in range(4))
        if b in self.mine:
            self.mine[b].append((self.comm.rank, frags))
            self.surf[b] = None if parts[0][4] is None else np.concatenate([q[4] for q in parts])
        else:
            self.sends.append(self.comm.isend((b, self.comm.rank, frags), dest=b % self.comm.size, tag=FRAGS))


def render(comm, pipe, camera, tf, sched, sink=None, *, max_bytes=None, timeout: float = TIMEOUT) -> dict:
    """This rank's part of CAMERA's frame: every block traced through the part (one plan, one pass over the
    blocks), each block's fragments sent to its owner; the blocks this rank owns composited and sent to rank
    0, which hands them to SINK(row0, rows) in row order. Returns this rank's stats with `rays_composited`,
    the covered pixels of the blocks it owns (a pixel is one ray, whatever parts it crosses)."""
    t0 = time.perf_counter()
    camera = camera.whole()
    W = camera.width
    blocks = blocks_of(camera.height, comm.size)
    plan = pipe.plan(camera, tf, sched, max_bytes)
    out = _BlockSink(comm, blocks, W)

    def finish(p, band):
        frags, surf = read_fragments(pipe, p, band)
        return (frags, surf, band.rows), None

    res = pipe.render_bands(plan, out, keep_work=False, blocks=blocks, finish=finish)
    owed = {b: set(range(comm.size)) - {comm.rank} for b in out.mine}
    for _ in range(len(out.mine) * (comm.size - 1)):
        _src, (b, src, frags) = receive(comm, FRAGS, timeout, set().union(*owed.values()))
        out.mine[b].append((src, frags))
        owed[b].discard(src)
    rays, images, sends = 0, {}, out.sends
    for b, got in out.mine.items():
        row0, rows = blocks[b]
        rgba, hit = composite(got, rows * W, out.surf.get(b))
        rays += hit
        img = rgba.reshape(rows, W, 4).astype(pipe.precision.dtype)
        if comm.rank == 0:
            images[b] = img
        else:
            sends.append(comm.isend((b, img), dest=0, tag=ROWS))
    if comm.rank == 0:
        for _ in range(len(blocks) - len(images)):
            src, (b, img) = receive(comm, ROWS, timeout, {b % comm.size for b in range(len(blocks))} - {0})
            images[b] = img
        for b, (row0, _rows) in enumerate(blocks):
            if sink is not None:
                sink(row0, images.pop(b))
    for s in sends:
        s.wait()
    stats = dict(res.stats)
    stats.update(rays_composited=rays, busy_s=time.perf_counter() - t0)
    return stats


class MpiData(Runner):
    """Data mode: each rank holds its part of the mesh (scatter), traces every block through it and sends each
    block's fragments to the block's owner; rank 0 writes. Every call is collective: the other ranks render
    what rank 0 sends (its camera, transfer function, scheduler, surface and clip planes: they hold no whole
    mesh) and get None."""

    name = "MPI data"

    def __init__(self, pipelines, comm, timeout: float = TIMEOUT):
        super().__init__(pipelines)
        self.comm, self.timeout = comm, float(timeout)
        self.root = comm.rank == 0
        self._faulted = False

    def local(self) -> Runner:
        raise UsageError("an orbit renders whole frames per rank: it needs --distribute image")

    def failed(self, exc: BaseException) -> None:
        fail(self.comm, exc)

    def run(self, args: FrameArgs, sink) -> dict | None:
        comm, pipe = self.comm, self.pipeline
        if self.root:
            if args.aov:
                raise UsageError("--aov is not available with --distribute data")
            msg = _message(args)
            for w in range(1, comm.size):
                comm.send(("frame", msg), dest=w, tag=CONTROL)
        else:
            _kind, msg = comm.recv(source=0, tag=CONTROL)
            args = _received(msg)
            for p in self.pipelines:
                p.set_surface(args.surface)   # rank 0's, made from the whole mesh
                p.set_look(args.clip, args.shade, args.iso)
        t0 = time.perf_counter()
        if not self._faulted:
            self._faulted = True
            _fault(comm.rank)
        st = render(comm, pipe, args.camera, args.tf, args.scheduler, sink if self.root else None,
                    max_bytes=args.max_bytes, timeout=self.timeout)
        mine = (st, pipe.device.name, len(pipe.mesh.tets), pipe.device_mesh_bytes)
        if not self.root:
            comm.send(mine, dest=0, tag=STATS)
            return None
        got = {0: mine}
        while len(got) < comm.size:
            src, msg = receive(comm, STATS, self.timeout, set(range(1, comm.size)) - set(got))
            got[src] = msg
        parts = [got[r][0] for r in range(comm.size)]
        devices = [{"name": name, "rank": r, "rays": st["rays_composited"], "cell_steps": st["cell_steps"],
                    "busy_s": st["busy_s"], "bands": st["bands"], "tets": tets, "device_mesh_bytes": nbytes}
                   for r, (st, name, tets, nbytes) in sorted(got.items())]
        out = merge_frame_stats(parts, devices, time.perf_counter() - t0)
        out["rays"] = sum(st["rays_composited"] for st in parts)   # a pixel is one ray, whatever parts it crosses
        out["visible_faces"] = sum(st["visible_faces"] for st in parts)   # each rank's part has its own
        out["rays_per_s"] = out["rays"] / out["timings_s"]["traverse"] if out["timings_s"]["traverse"] > 0 else 0.0
        return out
