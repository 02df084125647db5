"""One frame over several devices in one process: image blocks in a shared queue, each device taking the
next when it finishes one, so a fast GPU and a slow CPU both stay busy to the end of the frame (the seed
paper's CPU-GPU cooperation, VFRay-CPU-GPU, generalised to any number of devices).

A block is a run of full rows, a multiple of 16 (the EXR's chunks) but the frame's last, as the bands of one
device are. Every pixel is computed by exactly one device with the same kernels, and a pixel's ray does not
depend on the band it is in (vfray.camera.Camera.band), so the image is bitwise a one-device render's when
the devices are of one kind. Each device plans the frame itself (its visible faces, boxes and budget: an
equal share of what --max-memory leaves to the bands) in a thread of its own; blocks reach the sink in row
order from the caller's thread, whichever device finished them."""

from __future__ import annotations

import collections
import concurrent.futures
import threading
import time

from ..kernels import forget_thread
from ..stats import merge_scheduler_stats
from .runner import FrameArgs, InOrder, OneDevice, Runner

# Blocks per device in a frame: enough that the last blocks, taken by whichever device is free, even out
# the devices' speeds and the blocks' unequal costs.
BLOCKS_PER_DEVICE = 4
ALIGN = 16


def blocks_of(height: int, workers: int) -> list[tuple[int, int]]:
    """The frame's image blocks (row0, rows) for WORKERS devices."""
    step = max(ALIGN, -(-height // (BLOCKS_PER_DEVICE * workers) // ALIGN) * ALIGN)
    return [(r, min(step, height - r)) for r in range(0, height, step)]


# Counts summed over the devices, and those every device reports alike (the frame's, not its share).
_SUMMED = ("rays", "segments", "cell_steps", "lost_rays", "visible_faces", "bands", "band_splits")


def merge_frame_stats(parts: list[dict], devices: list[dict], wall_s: float) -> dict:
    """The frame's --stats from each device's (PARTS, their frame_statistics of the blocks it rendered):
    counts summed, band lists joined, the slowest device's stage times (they ran at once), and `devices`."""
    out = dict(parts[0])
    for k in _SUMMED:
        out[k] = sum(p.get(k, 0) for p in parts)
    out["visible_faces"] = parts[0]["visible_faces"]   # every device found the frame's faces
    out["band_rows"] = [r for p in parts for r in p["band_rows"]]
    out["max_depth_complexity"] = max(p["max_depth_complexity"] for p in parts)
    out["lost_detail"] = {k: sum(p["lost_detail"].get(k, 0) for p in parts) for k in parts[0]["lost_detail"]}
    out["timings_s"] = {k: max(p["timings_s"].get(k, 0.0) for p in parts) for k in parts[0]["timings_s"]}
    out["timings_s"]["total"] = wall_s
    device_s: dict = {}
    launches: collections.Counter = collections.Counter()
    for p in parts:
        for k, v in p["device_s"].items():
            device_s[k] = device_s.get(k, 0.0) + v
        launches.update(p["launches"])
    out["device_s"], out["launches"] = device_s, dict(launches)
    out["scheduler_stats"] = merge_scheduler_stats([p["scheduler_stats"] for p in parts])
    tr = out["timings_s"]["traverse"]
    out["steps_per_s"] = out["cell_steps"] / tr if tr > 0 else 0.0
    out["rays_per_s"] = out["rays"] / tr if tr > 0 else 0.0
    out["devices"] = devices
    return out


class BlockQueue:
    """The shared queue: `take()` gives a device its next block, None when the frame has none left."""

    def __init__(self, blocks):
        self._left = collections.deque(blocks)
        self._lock = threading.Lock()
        self.stopped = False

    def take(self):
        with self._lock:
            return None if self.stopped or not self._left else self._left.popleft()

    def stop(self) -> None:
        with self._lock:
            self.stopped = True

    def stream(self, first):
        block = first
        while block is not None:
            yield block
            block = self.take()


def render_frame(pipelines, camera, tf, schedulers, sink, *, max_bytes: int | None = None, aov: bool = False,
                 names=None, sink_bytes: int = 0) -> dict:
    """CAMERA's frame over PIPELINES (one per device, each with its scheduler of SCHEDULERS), each band handed
    to SINK(row0, image, extra) in row order from this thread; returns the frame's stats with `devices`
    (each device's name, rays, cell_steps, busy_s). An exception on any device stops the others' next blocks
    and is raised here."""
    t0 = time.perf_counter()
    camera = camera.whole()
    blocks = BlockQueue(blocks_of(camera.height, len(pipelines)))
    order = InOrder(sink)

    def work(pipe, sched):
        start = time.perf_counter()
        try:
            first = blocks.take()
            if first is None:
                return None, 0.0
            plan = pipe.plan(camera, tf, sched, max_bytes, aov=aov, workers=len(pipelines), sink_bytes=sink_bytes)
            res = pipe.render_bands(plan, order.put, keep_work=False, blocks=blocks.stream(first))
            return res.stats, time.perf_counter() - start
        finally:
            forget_thread()

    with concurrent.futures.ThreadPoolExecutor(len(pipelines), thread_name_prefix="vfray-device") as pool:
        futures = [pool.submit(work, p, s) for p, s in zip(pipelines, schedulers)]
        try:
            while order.row < camera.height:
                if not order.drain():
                    failed = next((f for f in futures if f.done() and f.exception() is not None), None)
                    if failed is not None:
                        raise failed.exception()
                    if all(f.done() for f in futures) and not order.drain():
                        raise RuntimeError(f"no device rendered row {order.row}")   # a bug, not a user error
                    order.wait(0.05)
        except BaseException:
            blocks.stop()
            raise
        results = [f.result() for f in futures]
    parts, devices = [], []
    for pipe, (st, busy), name in zip(pipelines, results, names or [p.device.name for p in pipelines]):
        devices.append({"name": name, "rays": st["rays"] if st else 0, "cell_steps": st["cell_steps"] if st else 0,
                        "busy_s": busy, "bands": st["bands"] if st else 0})
        if st:
            parts.append(st)
    return merge_frame_stats(parts, devices, time.perf_counter() - t0)


class Devices(Runner):
    """The frame's image blocks shared by the devices of this process, one thread each (render_frame)."""

    name = "devices"

    def run(self, args: FrameArgs, sink) -> dict:
        scheds = schedulers_for(args.scheduler, len(self.pipelines))
        return render_frame(self.pipelines, args.camera, args.tf, scheds, sink, max_bytes=args.max_bytes,
                            aov=args.aov, sink_bytes=args.sink_bytes)


def local_runner(pipelines) -> Runner:
    """This process's devices: one, or several sharing the frame's blocks."""
    return Devices(pipelines) if len(pipelines) > 1 else OneDevice(pipelines)


def pipelines_for(mesh, devices, max_steps=None) -> list:
    """A pipeline of MESH (a prepared TetMesh) per device of DEVICES; a device on a context already holding
    the mesh (a SPEC named twice) is another queue on it (Pipeline.on_queue), not another upload."""
    from ..pipeline import Pipeline

    out = []
    for dev in devices:
        same = next((p for p in out if p.ctx is dev.context), None)
        out.append(same.on_queue(dev) if same is not None else Pipeline(mesh, dev, max_steps=max_steps))
    return out


def schedulers_for(scheduler, n: int) -> list:
    """SCHEDULER and N - 1 more like it: one per device thread (a scheduler keeps no frame state, but one
    each keeps it that way)."""
    from ..schedulers import create

    return [scheduler] + [create(scheduler.name, **scheduler.params) for _ in range(n - 1)]


def render_image(pipelines, camera, tf, scheduler, *, max_bytes=None, aov: bool = False):
    """The whole frame in memory over PIPELINES: (image, stats, aovs or None), as Pipeline.render gives."""
    from ..frame import WholeFrame

    camera = camera.whole()
    whole = WholeFrame(camera, pipelines[0].precision.dtype, aov)
    stats = Devices(pipelines).frame(FrameArgs(camera, tf, scheduler, max_bytes, aov, whole.nbytes), whole.keep)
    return whole.image, stats, whole.aovs
