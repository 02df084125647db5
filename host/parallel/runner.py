"""The frame runner's contract, the one-device runner, and the in-order band sink the others share.

A runner renders a frame with the pipelines it was made with and hands every band to a sink, SINK(row0,
image, aovs) (aovs None without AOVs), in row order, on the process that gets the image (its `root`: the one
process, or MPI rank 0). A frame is two calls: `plan` (on one device this is the pipeline's plan, which
refuses a memory budget too small for any band before an output file exists) and `run` (the bands: the
frame's statistics on the root, None elsewhere). Renderer.render, Renderer.render_to_file and the orbit call
them; the Renderer chooses its runner once (vfray.parallel.runner_for), so a new way of sharing a frame is
one module.
"""

from __future__ import annotations

import dataclasses
import threading
import time


class FrameCancelled(Exception):
    """A frame stopped between bands because its caller asked (vfray.Renderer.render's `cancel`)."""


@dataclasses.dataclass
class FrameArgs:
    """What a frame is rendered from, as the caller resolved it (MPI runners send it to the other ranks)."""

    camera: object
    tf: object
    scheduler: object
    max_bytes: int | None = None
    aov: bool = False
    sink_bytes: int = 0       # bytes the sink holds (a whole frame in memory), counted in the band budget
    surface: object = None    # the frame's surfaces.Surface (MPI data mode sends it: other ranks hold no mesh)
    clip: object = None       # the frame's clip planes ((n, 4) world, vfray.look.planes_of), or None
    shade: dict | None = None  # the volume's shading (RenderOptions.shade_params), or None
    iso: object = None        # the isovalues' table (vfray.look.iso_table), or None


class Runner:
    """Who renders which band, and where the bands go. `root`: whether this process gets the image."""

    root = True
    name = "one device"

    def __init__(self, pipelines):
        self.pipelines = list(pipelines)

    @property
    def pipeline(self):
        return self.pipelines[0]

    def plan(self, args: FrameArgs):
        """What `run` needs: checked as far as can be before any band (and any output) exists."""
        return args

    def run(self, planned, sink) -> dict | None:
        raise NotImplementedError

    def frame(self, args: FrameArgs, sink) -> dict | None:
        return self.run(self.plan(args), sink)

    def local(self) -> Runner:
        """This process's own devices as a runner of their own (an MPI orbit renders whole frames per rank)."""
        return self

    def failed(self, exc: BaseException) -> None:
        """EXC ended a frame on this process (after the outputs' temporaries are gone): the MPI runners end the
        job with one line from rank 0; here the caller raises it as it is."""


class OneDevice(Runner):
    """The frame's bands on one device, in row order, from the caller's thread."""

    def plan(self, args: FrameArgs):
        return self.pipeline.plan(args.camera, args.tf, args.scheduler, args.max_bytes, aov=args.aov,
                                  sink_bytes=args.sink_bytes)

    def run(self, planned, sink) -> dict:
        return self.pipeline.render_bands(planned, sink, keep_work=False).stats


class InOrder:
    """Bands put from any thread, in any order (`put`), handed to SINK in row order from the thread that calls
    `drain`; `row` is the next row the sink is owed."""

    def __init__(self, sink):
        self.sink = sink
        self.row = 0
        self._ready: dict = {}
        self._cond = threading.Condition()

    def put(self, row0, image, extra=None) -> None:
        with self._cond:
            self._ready[row0] = (image, extra)
            self._cond.notify_all()

    def wait(self, timeout: float) -> None:
        """Until the next band is in or TIMEOUT seconds passed."""
        with self._cond:
            if self.row not in self._ready:
                self._cond.wait(timeout)

    def drain(self) -> bool:
        """Hand every band that is next in row order to the sink; whether any was."""
        emitted = False
        while True:
            with self._cond:
                item = self._ready.pop(self.row, None)
            if item is None:
                return emitted
            image, extra = item
            self.sink(self.row, image, extra)
            self.row += len(image)
            emitted = True


class Behind:
    """A sink that hands each band to SINK in a thread of its own, one band behind: the next band renders while
    this one is written (the band budget counts the band it holds: vfray.blocks.SINK_BANDS). A band waits
    for the one before it to be written, so the bands reach SINK in the order they came; `waited` is the
    seconds the caller spent waiting for the writer. Used as a context manager: leaving it waits for the last
    band, and the writer's exception is raised in the caller's thread."""

    def __init__(self, sink):
        self.sink = sink
        self.waited = 0.0
        self._thread = None
        self._error = None

    def __call__(self, row0, image, extra=None) -> None:
        self._join()
        self._thread = threading.Thread(target=self._write, args=(row0, image, extra), name="vfray-writer",
                                        daemon=True)
        self._thread.start()

    def _write(self, row0, image, extra) -> None:
        try:
            self.sink(row0, image, extra)
        except BaseException as exc:   # noqa: BLE001 - raised in the caller's thread (_join)
            self._error = exc

    def _join(self) -> None:
        if self._thread is not None:
            t0 = time.perf_counter()
            self._thread.join()
            self.waited += time.perf_counter() - t0
            self._thread = None
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is None:
            self._join()
        elif self._thread is not None:   # failing already: the writer finishes before the outputs are removed
            self._thread.join()
        return False
