"""`mpiexec -n N vfray render …`: one frame over every MPI rank, image-parallel (vfray[mpi]: mpi4py, MPICH).

Every rank reads the mesh and opens its devices; rank 0 hands out the frame's image blocks (vfray.distribute's,
the same rows) one at a time to whichever rank asks, renders blocks itself in a thread meanwhile, gathers the
finished bands and alone writes the outputs, through temporary files renamed when whole. A pixel is rendered
by one rank with the same kernels as in one process, so the image is bitwise one process's.

Failures end the job non-zero and leave no output: an exception on any rank makes rank 0 print one line
`vfray: rank K: …` and abort; a rank killed outright ends the job (the launcher's doing: it kills the others
with SIGKILL, so rank 0's temporary files, `.NAME.*` beside the outputs, remain, as after any SIGKILL; the
outputs never appear); a rank silent longer than `--mpi-timeout` seconds in a frame (from its start to the
rank's last band) is reported by rank 0, which aborts. For the tests, $VFRAY_MPI_FAULT=RANK:raise|exit|hang
makes that rank fail so as its first frame starts.
"""

from __future__ import annotations

import os
import sys
import threading
import time

import numpy as np

from .distribute import BlockQueue, blocks_of, merge_frame_stats
from .errors import VfrayError
from .kernels import forget_thread

TIMEOUT = 60.0   # --mpi-timeout's default, seconds
FAULT_ENV = "VFRAY_MPI_FAULT"
# message tags
CONTROL, REQUEST, BLOCK, BAND, STATS, ERROR = range(1, 7)
_SIZE_ENV = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS", "PMIX_SIZE")


def launched() -> bool:
    """Whether this process is one of several ranks (an MPI launcher's environment), without starting MPI."""
    return any(int(os.environ.get(k, "1") or 1) > 1 for k in _SIZE_ENV)


def comm():
    try:
        from mpi4py import MPI
    except ImportError:
        raise VfrayError("running under mpiexec needs mpi4py: pip install 'vfray[mpi]'") from None
    return MPI.COMM_WORLD


class RankFailed(VfrayError):
    """Another rank failed or fell silent (raised on rank 0, so that its outputs' temporaries are removed on
    the way out before the job is aborted)."""


def fail(c, exc: BaseException) -> None:
    """End the job for EXC on this rank: rank 0 prints `vfray: rank K: …` (its own, or what a rank sent) and
    aborts every rank; another rank sends its line to rank 0 and waits to be aborted."""
    if isinstance(exc, RankFailed) and c.rank == 0:
        _abort(c, f"vfray: {exc.args[0]}")
    line = f"{type(exc).__name__}: {exc}" if not isinstance(exc, VfrayError) else str(exc)
    line = line.splitlines()[0] if line else type(exc).__name__
    if c.rank == 0:
        _abort(c, f"vfray: rank 0: {line}", getattr(exc, "exit_code", 1))
    c.send(line, dest=0, tag=ERROR)
    time.sleep(TIMEOUT)   # rank 0 aborts the job on receiving it; should it be gone, end anyway
    os._exit(1)


def receive(c, tag: int, timeout: float, expect=()):
    """(source, message) of the next message of TAG, polled so that a rank's failure or silence ends the job:
    a rank's ERROR raises RankFailed with its line; nothing for TIMEOUT seconds raises RankFailed naming the
    ranks EXPECT still owes."""
    from mpi4py import MPI

    status, t0 = MPI.Status(), time.perf_counter()
    while True:
        if c.Iprobe(source=MPI.ANY_SOURCE, tag=ERROR, status=status):
            src = status.Get_source()
            raise RankFailed(f"rank {src}: {c.recv(source=src, tag=ERROR)}")
        if c.Iprobe(source=MPI.ANY_SOURCE, tag=tag, status=status):
            src = status.Get_source()
            return src, c.recv(source=src, tag=tag)
        if time.perf_counter() - t0 > timeout:
            who = ", ".join(str(r) for r in sorted(expect)) or "?"
            raise RankFailed(f"rank {who}: silent for {timeout:.0f} s in a frame (--mpi-timeout {timeout:g})")
        time.sleep(0.001)   # MPICH's blocking receives would spin a core the renderer needs


def _abort(c, line: str, code: int = 1) -> None:
    print(line, file=sys.stderr, flush=True)
    c.Abort(code if code else 1)
    os._exit(code if code else 1)   # MPI_Abort may return before the launcher ends the job


def _fault(rank: int) -> None:
    spec = os.environ.get(FAULT_ENV, "")
    if not spec or int(spec.split(":")[0]) != rank:
        return
    kind = spec.split(":")[1]
    if kind == "raise":
        raise RuntimeError(f"injected fault ({FAULT_ENV}={spec})")
    if kind == "exit":
        os._exit(9)   # killed outright: no message, no cleanup
    if kind == "hang":
        time.sleep(3600)


def _rank0_thread(work, local: dict) -> threading.Thread:
    """Rank 0's own share of the work, WORK(), in a thread beside the one that serves the ranks (MPI calls stay
    in the main thread); an exception lands in LOCAL["error"] for the main thread to raise."""
    def run():
        try:
            _fault(0)
            work()
        except BaseException as exc:   # noqa: BLE001 - reported through the main thread
            local["error"] = exc
        finally:
            forget_thread()

    thread = threading.Thread(target=run, name="vfray-rank0", daemon=True)
    thread.start()
    return thread


class Coordinator:
    """Rank 0's side: Renderer.render_to_file calls `frame` for every frame it renders (warm-ups included)."""

    def __init__(self, c, timeout: float = TIMEOUT):
        self.c, self.timeout = c, float(timeout)
        self.workers = list(range(1, c.size))

    def frame(self, renderer, camera, tf, sched, sink, *, max_bytes=None, aov=False) -> dict:
        c = self.c
        for w in self.workers:
            c.send(("frame", camera), dest=w, tag=CONTROL)   # an orbit's frames each have theirs
        pipe = renderer.pipeline
        blocks = BlockQueue(blocks_of(camera.height, c.size))
        ready: dict = {}
        lock = threading.Lock()
        local: dict = {}
        t0 = time.perf_counter()

        def keep(row0, image, extra=None):
            with lock:
                ready[row0] = (image, extra)

        def render_local():
            start = time.perf_counter()
            first = blocks.take()
            if first is None:
                local["stats"] = None
                return
            plan = pipe.plan(camera, tf, sched, max_bytes, aov=aov)
            local["stats"] = pipe.render_bands(plan, keep, keep_work=False, blocks=blocks.stream(first)).stats
            local["busy"] = time.perf_counter() - start

        thread = _rank0_thread(render_local, local)
        stats: dict = {}
        holding = dict.fromkeys(self.workers, time.perf_counter())   # rank -> when last heard, until its stats
        row = 0
        from mpi4py import MPI

        status = MPI.Status()
        while row < camera.height or len(stats) < len(self.workers) or thread.is_alive():
            busy = False
            while c.Iprobe(source=MPI.ANY_SOURCE, tag=MPI.ANY_TAG, status=status):
                busy = True
                src, tag = status.Get_source(), status.Get_tag()
                msg = c.recv(source=src, tag=tag)
                if tag == ERROR:
                    raise RankFailed(f"rank {src}: {msg}")
                elif tag == REQUEST:
                    block = blocks.take()
                    c.send(block, dest=src, tag=BLOCK)
                    holding[src] = time.perf_counter()
                elif tag == BAND:
                    with lock:
                        ready[msg[0]] = (msg[1], msg[2])
                    holding[src] = time.perf_counter()
                elif tag == STATS:
                    stats[src] = msg
                    holding.pop(src, None)
            if "error" in local:
                raise local["error"]
            now = time.perf_counter()
            for w, since in list(holding.items()):
                if now - since > self.timeout:
                    raise RankFailed(f"rank {w}: silent for {now - since:.0f} s in a frame (--mpi-timeout "
                                     f"{self.timeout:g})")
            while True:
                with lock:
                    item = ready.pop(row, None)
                if item is None:
                    break
                busy = True
                image, extra = item
                if extra is None:
                    sink(row, image)
                else:
                    sink(row, image, extra)
                row += len(image)
            if not busy:
                time.sleep(0.001)   # MPICH's blocking receives would spin a core the renderer needs
        thread.join()
        parts, devices = [], []
        if local.get("stats"):
            parts.append(local["stats"])
        devices.append(_device(0, pipe.device.name, local.get("stats"), local.get("busy", 0.0)))
        for w in self.workers:
            st, name, busy = stats[w]
            if st:
                parts.append(st)
            devices.append(_device(w, name, st, busy))
        return merge_frame_stats(parts, devices, time.perf_counter() - t0)

    def end(self) -> None:
        for w in self.workers:
            self.c.send("end", dest=w, tag=CONTROL)


def _device(rank, name, st, busy) -> dict:
    return {"name": name, "rank": rank, "rays": st["rays"] if st else 0, "cell_steps": st["cell_steps"] if st else 0,
            "busy_s": busy, "bands": st["bands"] if st else 0}


def serve(c, renderer, camera, tf, scheduler, *, aov=(), **options) -> None:
    """A rank > 0: the frames rank 0 asks for, block by block, until it says the job has ended."""
    from .api import aov_names

    camera, tf, sched, max_bytes = renderer._frame(camera, tf, scheduler, options)
    names = aov_names(aov)
    renderer._build(sched, bool(names))
    pipe = renderer.pipeline
    faulted = False
    while (msg := c.recv(source=0, tag=CONTROL)) != "end":
        camera = msg[1]
        start = time.perf_counter()
        if not faulted:
            faulted = True
            _fault(c.rank)

        def take():
            c.send(None, dest=0, tag=REQUEST)
            return c.recv(source=0, tag=BLOCK)

        def stream(first):
            block = first
            while block is not None:
                yield block
                block = take()

        def send(row0, image, extra=None):
            c.send((row0, np.ascontiguousarray(image), extra), dest=0, tag=BAND)

        first = take()
        st = None
        if first is not None:
            plan = pipe.plan(camera, tf, sched, max_bytes, aov=bool(names))
            st = pipe.render_bands(plan, send, keep_work=False, blocks=stream(first)).stats
        c.send((st, pipe.device.name, time.perf_counter() - start), dest=0, tag=STATS)


def orbit_frames(c, orbit, todo, bar=None, timeout: float = TIMEOUT) -> list[float]:
    """Rank 0 of `mpiexec … vfray orbit`: the frames TODO (what a resumed orbit still needs) handed out whole,
    one at a time, to whichever rank asks, rank 0 rendering frames in a thread meanwhile; BAR counts them.
    Every rank writes the frames it renders (each whole, renamed when done). The seconds of each frame."""
    from mpi4py import MPI

    frames = BlockQueue(todo)
    seconds: list = []
    local: dict = {}

    def render_local():
        while (k := frames.take()) is not None:
            seconds.extend(orbit.render([k]))
            local["done"] = local.get("done", 0) + 1

    thread = _rank0_thread(render_local, local)
    status, ended = MPI.Status(), set()
    heard = dict.fromkeys(range(1, c.size), time.perf_counter())
    shown = 0
    while len(ended) < c.size - 1 or thread.is_alive():
        busy = False
        while c.Iprobe(source=MPI.ANY_SOURCE, tag=MPI.ANY_TAG, status=status):
            busy = True
            src, tag = status.Get_source(), status.Get_tag()
            msg = c.recv(source=src, tag=tag)
            heard[src] = time.perf_counter()
            if tag == ERROR:
                raise RankFailed(f"rank {src}: {msg}")
            if tag == REQUEST:
                if msg is not None:   # the seconds of the frame it finished
                    seconds.append(msg)
                    local["remote"] = local.get("remote", 0) + 1
                k = frames.take()
                c.send(k, dest=src, tag=BLOCK)
                if k is None:
                    ended.add(src)
                    heard.pop(src, None)
        if "error" in local:
            raise local["error"]
        done = local.get("done", 0) + local.get("remote", 0)
        if bar is not None and done > shown:
            bar.step(done - shown)
            bar.update()
            shown = done
        now = time.perf_counter()
        for w, since in heard.items():
            if now - since > timeout:
                raise RankFailed(f"rank {w}: silent for {now - since:.0f} s on a frame (--mpi-timeout {timeout:g})")
        if not busy:
            time.sleep(0.005)
    thread.join()
    return seconds


def orbit_runner(c, timeout: float = TIMEOUT):
    """Rank 0's vfray.orbit runner: whole frames over the ranks (orbit_frames) when there are at least as many
    frames to render as ranks; else each frame's image blocks over the ranks (Coordinator)."""
    def run(orbit, todo, bar):
        whole = len(todo) >= c.size
        c.bcast("frames" if whole else "blocks", root=0)
        if whole:
            return orbit_frames(c, orbit, todo, bar, timeout)
        orbit.renderer.coordinator = Coordinator(c, timeout)
        try:
            return orbit.render(todo, bar)
        finally:
            orbit.renderer.coordinator.end()
            orbit.renderer.coordinator = None
    return run


def orbit_serve(c, orbit) -> None:
    """A rank > 0 of `mpiexec … vfray orbit`: whole frames as rank 0 hands them out until it has none, or, with
    fewer frames than ranks, the blocks of each frame."""
    if c.bcast(None, root=0) == "blocks":
        o = orbit
        serve(c, o.renderer, o.base, o.tf, o.scheduler, **o.options)
        return
    _fault(c.rank)
    c.send(None, dest=0, tag=REQUEST)
    while (k := c.recv(source=0, tag=BLOCK)) is not None:
        c.send(orbit.render([k])[0], dest=0, tag=REQUEST)
