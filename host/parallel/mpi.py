"""`mpiexec -n N vfray render …`: one frame over every MPI rank, image-parallel (vfray[mpi]: mpi4py, MPICH).

Every rank reads the mesh and opens its devices (a vfray.Renderer each: every call of it collective); rank 0
hands out the frame's image blocks (vfray.parallel.distribute's, the same rows) one at a time to whichever
rank asks, renders blocks itself in a thread meanwhile, gathers the finished bands and alone writes the
outputs, through temporary files renamed when whole. A pixel is rendered by one rank with the same kernels as
in one process, so the image is bitwise one process's.

Failures end the job non-zero and leave no output: an exception on any rank makes rank 0 print one line
`vfray: rank K: …` and abort; a rank killed outright ends the job (the launcher's doing: it kills the others
with SIGKILL, so rank 0's temporary files, `.NAME.*` beside the outputs, remain, as after any SIGKILL; the
outputs never appear); a rank silent longer than `--mpi-timeout` seconds in a frame (from its start to the
rank's last band) is reported by rank 0, which aborts. For the tests, $VFRAY_MPI_FAULT=RANK:raise|exit|hang
makes that rank fail so as its first frame starts.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
import threading
import time

import numpy as np

from ..errors import VfrayError
from ..kernels import forget_thread
from .distribute import BlockQueue, blocks_of, local_runner, merge_frame_stats
from .runner import FrameArgs, InOrder, Runner

TIMEOUT = 60.0   # --mpi-timeout's default, seconds
FAULT_ENV = "VFRAY_MPI_FAULT"
# message tags
CONTROL, REQUEST, BLOCK, BAND, STATS, ERROR = range(1, 7)
_SIZE_ENV = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS", "PMIX_SIZE")


def launched() -> bool:
    """Whether this process is one of several ranks (an MPI launcher's environment), without starting MPI."""
    return any(int(os.environ.get(k, "1") or 1) > 1 for k in _SIZE_ENV)


def world_comm():
    try:
        from mpi4py import MPI
    except ImportError:
        raise VfrayError("running under mpiexec needs mpi4py: pip install 'vfray[mpi]'") from None
    return MPI.COMM_WORLD


def world():
    """MPI's world communicator when a launcher started this process as one of several ranks, else None
    (mpi4py is imported only in the first case)."""
    if not launched():
        return None
    comm = world_comm()
    return comm if comm.size > 1 else None


@contextlib.contextmanager
def failing(comm):
    """Under COMM (None: one process), an exception inside ends the whole job with one line from rank 0 (fail)."""
    try:
        yield
    except BaseException as exc:
        if comm is not None:
            fail(comm, exc)
        raise


class RankFailed(VfrayError):
    """Another rank failed or fell silent (raised on rank 0, so that its outputs' temporaries are removed on
    the way out before the job is aborted)."""


def fail(comm, exc: BaseException) -> None:
    """End the job for EXC on this rank: rank 0 prints `vfray: rank K: …` (its own, or what a rank sent) and
    aborts every rank; another rank sends its line to rank 0 and waits to be aborted."""
    if isinstance(exc, RankFailed) and comm.rank == 0:
        _abort(comm, f"vfray: {exc.args[0]}")
    line = f"{type(exc).__name__}: {exc}" if not isinstance(exc, VfrayError) else str(exc)
    line = line.splitlines()[0] if line else type(exc).__name__
    if comm.rank == 0:
        _abort(comm, f"vfray: rank 0: {line}", getattr(exc, "exit_code", 1))
    comm.send(line, dest=0, tag=ERROR)
    time.sleep(TIMEOUT)   # rank 0 aborts the job on receiving it; should it be gone, end anyway
    os._exit(1)


def receive(comm, tag: int, timeout: float, expect=()):
    """(source, message) of the next message of TAG, polled so that a rank's failure or silence ends the job:
    a rank's ERROR raises RankFailed with its line; nothing for TIMEOUT seconds raises RankFailed naming the
    ranks EXPECT still owes."""
    from mpi4py import MPI

    status, t0 = MPI.Status(), time.perf_counter()
    while True:
        if comm.Iprobe(source=MPI.ANY_SOURCE, tag=ERROR, status=status):
            src = status.Get_source()
            raise RankFailed(f"rank {src}: {comm.recv(source=src, tag=ERROR)}")
        if comm.Iprobe(source=MPI.ANY_SOURCE, tag=tag, status=status):
            src = status.Get_source()
            return src, comm.recv(source=src, tag=tag)
        if time.perf_counter() - t0 > timeout:
            who = ", ".join(str(r) for r in sorted(expect)) or "?"
            raise RankFailed(f"rank {who}: silent for {timeout:.0f} s in a frame (--mpi-timeout {timeout:g})")
        time.sleep(0.001)   # MPICH's blocking receives would spin a core the renderer needs


def _abort(comm, line: str, code: int = 1) -> None:
    print(line, file=sys.stderr, flush=True)
    comm.Abort(code if code else 1)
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


def _rank0_thread(work, local: dict, fault: bool = True) -> threading.Thread:
    """Rank 0's own share of the work, WORK(), in a thread beside the one that serves the ranks (MPI calls stay
    in the main thread); an exception lands in LOCAL["error"] for the main thread to raise. FAULT: the first
    frame, where $VFRAY_MPI_FAULT strikes."""
    def run():
        try:
            if fault:
                _fault(0)
            work()
        except BaseException as exc:   # noqa: BLE001 - reported through the main thread
            local["error"] = exc
        finally:
            forget_thread()

    thread = threading.Thread(target=run, name="vfray-rank0", daemon=True)
    thread.start()
    return thread


def _message(args: FrameArgs) -> tuple:
    """ARGS as sent to the other ranks: the scheduler by name and parameters (each rank makes its own)."""
    sched = args.scheduler
    return dataclasses.replace(args, scheduler=None), (sched.name, dict(sched.params))


def _received(msg) -> FrameArgs:
    from ..schedulers import create

    args, (name, params) = msg
    return dataclasses.replace(args, scheduler=create(name, **params))


class MpiImage(Runner):
    """Image mode: every rank holds the mesh; rank 0 hands out the frame's image blocks one at a time to
    whichever rank asks, renders blocks itself in a thread meanwhile, and hands the bands to its sink in row
    order. Every call is collective: the other ranks render what rank 0 sends (its camera, transfer function
    and scheduler) and get None."""

    name = "MPI image"

    def __init__(self, pipelines, comm, timeout: float = TIMEOUT):
        super().__init__(pipelines)
        self.comm, self.timeout = comm, float(timeout)
        self.root = comm.rank == 0
        self.workers = list(range(1, comm.size))
        self._faulted = False

    def local(self) -> Runner:
        return local_runner(self.pipelines)

    def failed(self, exc: BaseException) -> None:
        fail(self.comm, exc)

    def run(self, args: FrameArgs, sink) -> dict | None:
        return self._coordinate(args, sink) if self.root else self._serve()

    def _coordinate(self, args: FrameArgs, sink) -> dict:
        comm = self.comm
        msg = _message(args)
        for w in self.workers:
            comm.send(("frame", msg), dest=w, tag=CONTROL)
        pipe = self.pipeline
        camera, tf, sched = args.camera.whole(), args.tf, args.scheduler
        blocks = BlockQueue(blocks_of(camera.height, comm.size))
        order = InOrder(sink)
        local: dict = {}
        t0 = time.perf_counter()

        def render_local():
            start = time.perf_counter()
            first = blocks.take()
            if first is None:
                local["stats"] = None
                return
            plan = pipe.plan(camera, tf, sched, args.max_bytes, aov=args.aov)
            local["stats"] = pipe.render_bands(plan, order.put, keep_work=False, blocks=blocks.stream(first)).stats
            local["busy"] = time.perf_counter() - start

        thread = _rank0_thread(render_local, local, fault=not self._faulted)
        self._faulted = True
        stats: dict = {}
        holding = dict.fromkeys(self.workers, time.perf_counter())   # rank -> when last heard, until its stats
        from mpi4py import MPI

        status = MPI.Status()
        while order.row < camera.height or len(stats) < len(self.workers) or thread.is_alive():
            busy = False
            while comm.Iprobe(source=MPI.ANY_SOURCE, tag=MPI.ANY_TAG, status=status):
                busy = True
                src, tag = status.Get_source(), status.Get_tag()
                got = comm.recv(source=src, tag=tag)
                if tag == ERROR:
                    raise RankFailed(f"rank {src}: {got}")
                elif tag == REQUEST:
                    comm.send(blocks.take(), dest=src, tag=BLOCK)
                    holding[src] = time.perf_counter()
                elif tag == BAND:
                    order.put(*got)
                    holding[src] = time.perf_counter()
                elif tag == STATS:
                    stats[src] = got
                    holding.pop(src, None)
            if "error" in local:
                raise local["error"]
            now = time.perf_counter()
            for w, since in list(holding.items()):
                if now - since > self.timeout:
                    raise RankFailed(f"rank {w}: silent for {now - since:.0f} s in a frame (--mpi-timeout "
                                     f"{self.timeout:g})")
            if order.drain():
                busy = True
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

    def _serve(self) -> None:
        """A rank > 0: rank 0's next frame, block by block as it hands them out."""
        comm = self.comm
        kind, msg = comm.recv(source=0, tag=CONTROL)
        args = _received(msg)
        start = time.perf_counter()
        if not self._faulted:
            self._faulted = True
            _fault(comm.rank)
        pipe = self.pipeline

        def take():
            comm.send(None, dest=0, tag=REQUEST)
            return comm.recv(source=0, tag=BLOCK)

        def send(row0, image, extra=None):
            comm.send((row0, np.ascontiguousarray(image), extra), dest=0, tag=BAND)

        first = take()
        st = None
        if first is not None:
            plan = pipe.plan(args.camera, args.tf, args.scheduler, args.max_bytes, aov=args.aov)
            st = pipe.render_bands(plan, send, keep_work=False, blocks=_blocks(first, take)).stats
        comm.send((st, pipe.device.name, time.perf_counter() - start), dest=0, tag=STATS)
        return None


def _blocks(first, take):
    block = first
    while block is not None:
        yield block
        block = take()


def _device(rank, name, st, busy) -> dict:
    return {"name": name, "rank": rank, "rays": st["rays"] if st else 0, "cell_steps": st["cell_steps"] if st else 0,
            "busy_s": busy, "bands": st["bands"] if st else 0}


def orbit_frames(comm, orbit, todo, bar=None, timeout: float = TIMEOUT) -> list[float]:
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
    heard = dict.fromkeys(range(1, comm.size), time.perf_counter())
    shown = 0
    while len(ended) < comm.size - 1 or thread.is_alive():
        busy = False
        while comm.Iprobe(source=MPI.ANY_SOURCE, tag=MPI.ANY_TAG, status=status):
            busy = True
            src, tag = status.Get_source(), status.Get_tag()
            msg = comm.recv(source=src, tag=tag)
            heard[src] = time.perf_counter()
            if tag == ERROR:
                raise RankFailed(f"rank {src}: {msg}")
            if tag == REQUEST:
                if msg is not None:   # the seconds of the frame it finished
                    seconds.append(msg)
                    local["remote"] = local.get("remote", 0) + 1
                k = frames.take()
                comm.send(k, dest=src, tag=BLOCK)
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


def orbit_runner(comm, timeout: float = TIMEOUT):
    """Rank 0's vfray.orbit runner: whole frames over the ranks (orbit_frames, each rank's devices alone) when
    there are at least as many frames to render as ranks; else each frame's image blocks over the ranks (the
    Renderer's own MpiImage runner: every frame a collective call)."""
    def run(orbit, todo, bar):
        whole = len(todo) >= comm.size
        comm.bcast(("frames", None) if whole else ("blocks", list(todo)), root=0)
        if not whole:
            return orbit.render(todo, bar)
        with orbit.renderer.alone():
            return orbit_frames(comm, orbit, todo, bar, timeout)
    return run


def orbit_serve(comm, orbit) -> None:
    """A rank > 0 of `mpiexec … vfray orbit`: whole frames as rank 0 hands them out until it has none, or, with
    fewer frames than ranks, its share of the blocks of each frame rank 0 renders."""
    kind, todo = comm.bcast(None, root=0)
    if kind == "blocks":
        orbit.render(todo)
        return
    with orbit.renderer.alone():
        _fault(comm.rank)
        comm.send(None, dest=0, tag=REQUEST)
        while (k := comm.recv(source=0, tag=BLOCK)) is not None:
            comm.send(orbit.render([k])[0], dest=0, tag=REQUEST)
