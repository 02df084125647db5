"""Image blocks: a frame cut into full-width row bands that fit a memory budget (`--max-memory`).

Band heights are multiples of 16, the EXR's ZIP chunk (vfray.exr), except the frame's last.
A band's memory is its pixel buffers (device and host) and its fragments; the fragments are
not known before the band's scan, so a band is planned from an upper bound (the visible
faces' pixel boxes, row by row) scaled by the ratio the bands so far showed, and split in
halves when its scan finds more than fit (vfray.pipeline.Pipeline.render_bands)."""

from __future__ import annotations

import dataclasses
import os
import re
import resource

import numpy as np

from .errors import BudgetError, UsageError
from .exr import ZIP_LINES

# The pipeline's own buffers (a scheduler adds its own: Scheduler.footprint). Device bytes per pixel
# (counts, offsets, fill: 12; the image: 16) and per fragment (colour, depth, face: 24); host bytes per pixel
# (the band's image read back). In float32; Budget.real_bytes scales the reals (image, colour, depth) for
# float64 (vfray.precision).
PIXEL_BYTES, FRAGMENT_BYTES = 12 + 16, 24
HOST_PIXEL_BYTES = 16
# Bands a sink may still hold while the next one renders (vfray.parallel.runner.Behind writes one behind).
SINK_BANDS = 1
# Per visible face, device and host: its index, box and visible-set size, and their copies for a band.
FACE_BYTES = 64
# Host scratch of any band: the writers' 16-line chunks and deflate state (25-45 MiB measured at 16384
# wide, docs/results.md "The memory budget on every runtime").
SCRATCH_BYTES = 64 << 20
# Of the host's free memory, the share the default budget takes at most.
FREE_SHARE = 0.8
# What the default budget gives a band, per device, beyond what the process holds: larger bands stop paying
# well below it (on Intel's CPU runtime the bands' CPU time is flat from 100 MiB to 3.5 GiB bands,
# docs/results.md "The memory budget on every runtime"). A frame whose 16-row bands need more gets more,
# up to the free share (Budget.make_room).
DEFAULT_BAND_BYTES = 512 << 20

_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


def parse_size(text: str) -> int:
    """Bytes of a size such as `1.5G`, `800M`, `64k`, `2GiB` or `1000000` (binary units)."""
    m = re.fullmatch(r"\s*(\d+(?:\.\d*)?|\.\d+)\s*([kKmMgGtT]?)(?:i?[bB])?\s*", str(text))
    if not m:
        raise UsageError("--max-memory must be a size such as 1.5G, 800M or 1000000", repr(text))
    n = int(float(m.group(1)) * _UNITS[m.group(2).upper()])
    if n <= 0:
        raise UsageError("--max-memory must be positive", repr(text))
    return n


def host_free_bytes() -> int | None:
    """MemAvailable of /proc/meminfo (Linux), else None."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def resident_bytes() -> int:
    """The process's resident memory now (/proc/self/statm), else its peak (getrusage)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def free_share(device) -> int:
    """The most the process may hold: what it holds now and a share of the host's free memory, and the
    device's global memory where that is not host memory (CPU devices allocate from the host)."""
    free = host_free_bytes()
    host = resident_bytes() + int(FREE_SHARE * free) if free is not None else device.global_mem_bytes
    return host if device.is_cpu else host + device.global_mem_bytes


def default_budget(device, before: int, workers: int = 1) -> tuple[int, int]:
    """(total, ceiling) of a frame without `--max-memory`: BEFORE (what is held before the first band) and
    a band of DEFAULT_BAND_BYTES for each of WORKERS devices, never more than the free share, which is also
    the ceiling a frame too dense for that may grow to."""
    ceiling = free_share(device)
    return min(ceiling, int(before) + max(int(workers), 1) * DEFAULT_BAND_BYTES), ceiling


@dataclasses.dataclass
class Budget:
    """The bytes bands may take: the total (`--max-memory` or `default_budget`) less what is held
    before the first band (the process, the mesh on host and device) and the frame's fixed costs."""

    total: int
    held: int            # the process's resident memory, plus the device mesh where it is not host memory
    fixed: int           # per-frame costs: visible faces, scratch, a sink holding the whole image
    device_limit: int    # device bytes a band may take (global memory less the mesh)
    alloc_limit: int     # the largest device buffer
    # The renderer's frame buffers only grow (vfray.frame.BufferPool): its pixel buffers stay as large as
    # the most pixels of a band so far, its fragment buffers as the most fragments (`grown`).
    peak_pixels: int = 0
    peak_frags: int = 0
    real_bytes: int = 4  # the kernels' reals: 8 with --precision double
    aov: bool = False    # the frame's AOVs: depth and steps per pixel on the device, steps per fragment
    surface: bool = False  # opaque surfaces: per pixel a depth key, a triangle id, the hit depth and colour
    workers: int = 1     # devices of one process rendering bands at once (vfray.parallel.distribute): each gets a share
    sched_fragment: int = 0   # the scheduler's bytes per fragment (Footprint.per_fragment), device and host
    ceiling: int = 0     # a default budget: the most make_room may raise the total to (else no more than it)

    @property
    def pixel_bytes(self) -> tuple[int, int]:
        """(device, host) bytes per pixel: the image is 4 reals; the AOVs add a depth (a real) and steps on
        the device, and on the host those read back, the fragment count and the depth's world-unit copy;
        the host's twice over while a sink still writes the band before (SINK_BANDS)."""
        extra = 4 * (self.real_bytes - 4)
        aov_device, aov_host = (self.real_bytes + 4, 2 * self.real_bytes + 8 + 4) if self.aov else (0, 0)
        surf = 4 + 4 + 5 * self.real_bytes if self.surface else 0
        host = (HOST_PIXEL_BYTES + extra + aov_host) * (1 + SINK_BANDS)
        return PIXEL_BYTES + extra + aov_device + surf, host

    @property
    def fragment_bytes(self) -> int:
        """Bytes per fragment: colour (4 reals) and depth (1) grow with the reals; the steps AOV adds 4; and the
        scheduler's own (counted as device bytes: its host share is small)."""
        return FRAGMENT_BYTES + 5 * (self.real_bytes - 4) + (4 if self.aov else 0) + self.sched_fragment

    @property
    def available(self) -> int:
        return (self.total - self.held - self.fixed) // self.workers

    def device_bytes(self, width: int, rows, frags) -> np.ndarray:
        npix = np.maximum(np.asarray(rows, np.int64) * width, self.peak_pixels)
        return (npix * self.pixel_bytes[0]
                + np.maximum(np.asarray(frags, np.int64), self.peak_frags) * self.fragment_bytes)

    def band_bytes(self, width: int, rows, frags) -> np.ndarray:
        """Bytes of bands of ROWS rows holding FRAGS fragments (arrays or scalars): device and host."""
        npix = np.asarray(rows, np.int64) * width
        host = npix * self.pixel_bytes[1]
        return self.device_bytes(width, rows, frags) + host

    def fits(self, width: int, rows, frags) -> np.ndarray:
        npix = np.asarray(rows, np.int64) * width
        f = np.asarray(frags, np.int64)
        biggest = 4 * self.real_bytes * np.maximum(npix, f)   # the image and the fragment colours
        return ((self.band_bytes(width, rows, frags) <= self.available)
                & (self.device_bytes(width, rows, frags) <= self.device_limit)
                & (biggest <= self.alloc_limit) & (f < 2**31))   # fragment offsets are int32

    def make_room(self, width: int, rows: int, frags: int) -> bool:
        """Whether a band of ROWS rows and FRAGS fragments fits, once a default budget has grown (up to its
        ceiling) to what that band needs: the default prefers small bands but refuses no frame the free
        memory holds."""
        need = self.held + self.fixed + self.workers * int(self.band_bytes(width, rows, frags))
        if self.total < need <= self.ceiling:
            self.total = need
        return bool(self.fits(width, rows, frags))

    def grown(self, pixels: int, frags: int) -> None:
        """A band of PIXELS pixels and FRAGS fragments has been allocated."""
        self.peak_pixels, self.peak_frags = max(self.peak_pixels, pixels), max(self.peak_frags, frags)

    def no_fit(self, width: int, rows: int, frags: int) -> BudgetError:
        need = int(self.band_bytes(width, rows, frags)) + self.held + self.fixed
        return BudgetError(f"a band of {rows} rows needs {need} bytes ({width}x{rows} pixels, {frags} ray segments, "
                           f"{self.held + self.fixed} held), {max(self.total, self.ceiling)} available",
                           "raise --max-memory or use a smaller image")


def make_budget(device, mesh_bytes: int, nv: int, max_bytes: int | None, *, sink_bytes: int = 0,
                pool_bytes: int = 0, pool_pixels: int = 0, pool_frags: int = 0, real_bytes: int = 4,
                aov: bool = False, surface_bytes: int = 0, workers: int = 1, footprint=None) -> Budget:
    """The budget of one frame on DEVICE: MESH_BYTES of mesh on it, NV visible faces, SINK_BYTES held by
    whoever takes the bands, the renderer's frame buffers as earlier frames left them (POOL_BYTES in all,
    room for POOL_PIXELS pixels and POOL_FRAGS fragments: the bands reuse them), and the scheduler's own
    buffers (FOOTPRINT, a vfray.schedulers.Footprint: per fragment, per visible face, fixed)."""
    from .schedulers import Footprint

    footprint = footprint or Footprint()
    # a CPU device's buffers are resident host memory: the pool's are counted as the bands', not twice
    held = max(resident_bytes() - int(pool_bytes) if device.is_cpu else resident_bytes() + int(mesh_bytes), 0)
    fixed = (nv * (FACE_BYTES + footprint.per_face) + SCRATCH_BYTES + footprint.fixed + int(sink_bytes)
             + int(surface_bytes))
    if max_bytes is None:
        total, ceiling = default_budget(device, held + fixed, workers)
    else:
        total = ceiling = int(max_bytes)
    return Budget(total=total, held=held, fixed=fixed,
                  device_limit=device.global_mem_bytes - int(mesh_bytes), alloc_limit=device.max_alloc_bytes,
                  peak_pixels=int(pool_pixels), peak_frags=int(pool_frags), real_bytes=int(real_bytes),
                  aov=bool(aov), surface=surface_bytes > 0, workers=max(int(workers), 1),
                  sched_fragment=footprint.per_fragment, ceiling=ceiling)


def fragment_bound(bbox: np.ndarray, height: int) -> np.ndarray:
    """Per frame row, an upper bound of its fragments: the widths of the visible faces' pixel boxes
    (I0, J0, I1, J1, exclusive ends, frame rows) that span it (every fragment lies in its face's box)."""
    box = np.asarray(bbox, np.int64).reshape(-1, 4)
    w = np.maximum(box[:, 2] - box[:, 0], 0)
    j0, j1 = np.clip(box[:, 1], 0, height), np.clip(box[:, 3], 0, height)
    diff = np.zeros(height + 1, np.int64)
    np.add.at(diff, j0, w)
    np.add.at(diff, j1, -w)
    return np.cumsum(diff[:-1])


class BandPlanner:
    """Cuts rows 0 .. H of a W-wide frame into bands, each the tallest that the budget allows by the
    fragment estimate; `observe` refines the estimate from each band's scan."""

    def __init__(self, budget: Budget, width: int, height: int, bound: np.ndarray):
        self.budget, self.width, self.height = budget, int(width), int(height)
        self.cum = np.concatenate([[0], np.cumsum(np.asarray(bound, np.int64))])
        self.ratio = 1.0     # fragments / bound assumed: 1 until a band's scan shows less
        self.seen = 0.0      # the largest ratio a scan showed (with a margin)
        min_rows = min(ZIP_LINES, self.height)
        if not budget.make_room(self.width, min_rows, 0):
            raise budget.no_fit(self.width, min_rows, 0)

    def bound(self, row0: int, rows: int) -> int:
        return int(self.cum[row0 + rows] - self.cum[row0])

    def estimate(self, row0: int, rows) -> np.ndarray:
        rows = np.asarray(rows, np.int64)
        return np.ceil(self.ratio * (self.cum[row0 + rows] - self.cum[row0])).astype(np.int64)

    def next_rows(self, row0: int) -> int:
        """The height of the band starting at ROW0: a multiple of 16, or the rest of the frame."""
        left = self.height - row0
        cand = np.r_[np.arange(ZIP_LINES, left, ZIP_LINES, dtype=np.int64), left]
        ok = self.budget.fits(self.width, cand, self.estimate(row0, cand))
        return int(cand[ok][-1]) if ok.any() else int(cand[0])   # the scan decides the smallest band

    def observe(self, row0: int, rows: int, frags: int) -> None:
        """A band's scan found FRAGS: later bands assume the largest ratio to the bound seen so far, and a margin."""
        b = self.bound(row0, rows)
        if b > 0:
            self.seen = max(self.seen, min(1.0, 1.25 * frags / b))
            self.ratio = self.seen

    def split(self, row0: int, rows: int, frags: int) -> int:
        """A band whose FRAGS do not fit: the height to try instead (half, a multiple of 16)."""
        if rows <= ZIP_LINES:
            raise self.budget.no_fit(self.width, rows, frags)
        self.observe(row0, rows, frags)
        half = (rows // 2) // ZIP_LINES * ZIP_LINES
        return max(ZIP_LINES, half)
