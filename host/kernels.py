"""Build the `.cl` programs once per (context, file, options) and launch every kernel through one labelled launcher."""

from __future__ import annotations

import collections
import importlib.resources
import pathlib
import threading
import time
import warnings

import numpy as np

from . import runtimes
from .errors import BuildError

# Exactness depends on IEEE float semantics: no fast-math, no mad, no denormal flushing (see cl/vf_tet.h).
BASE_OPTIONS = ("-cl-std=CL1.2",)


def cl_dir() -> pathlib.Path:
    """The folder holding the kernels (works for editable and normal installs)."""
    return pathlib.Path(str(importlib.resources.files("vfray.cl")))


_PROGRAMS: dict = {}
BUILD_SECONDS: dict = {}


def _defines(defines: dict | None) -> tuple[str, ...]:
    out = []
    for k, v in sorted((defines or {}).items()):
        out.append(f"-D{k}" if v is True else f"-D{k}={v}")
    return tuple(out)


def build(context, source: str | pathlib.Path, defines: dict | None = None, include_dirs=()):
    """Build SOURCE (a file name in vfray/cl or a path) once per context and options; return the cl.Program."""
    import pyopencl as cl

    path = pathlib.Path(source)
    if not path.is_absolute() and not path.exists():
        path = cl_dir() / source
    options = BASE_OPTIONS + _defines(defines) + tuple(f"-I{d}" for d in (cl_dir(), *include_dirs))
    # Headers are part of the key so an edited header rebuilds (PoCL's own cache keys on the
    # source only); their stat signature is enough to notice an edit without reading them.
    headers = tuple((p.name, st.st_mtime_ns, st.st_size) for p in sorted(cl_dir().glob("*.h")) for st in [p.stat()])
    st = path.stat()
    key = (context.int_ptr, str(path), st.st_mtime_ns, st.st_size, options, headers)
    prog = _PROGRAMS.get(key)
    if prog is None:
        text = path.read_text()
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                # a build that succeeds says nothing to the user: Intel's runtime logs every build's stages
                warnings.simplefilter("ignore", cl.CompilerWarning)
                prog = cl.Program(context, text).build(options=list(options))
        except cl.RuntimeError as exc:
            log = str(exc)
            if runtimes.unknown_cpu(log):   # one line: the cause and the remedy (--debug shows the log)
                raise BuildError(runtimes.unknown_cpu_message(context.devices[0])) from exc
            raise BuildError(f"OpenCL build of {path.name} failed:\n{log}", " ".join(options)) from exc
        BUILD_SECONDS[key] = time.perf_counter() - t0
        prog._vfray_kernels = {}
        _PROGRAMS[key] = prog
    return prog


def kernel(program, name: str):
    """Fetch each cl.Kernel once per thread and keep it (pyopencl creates a new one per attribute access). Per
    thread: a kernel's arguments are set, then it is enqueued, and two threads (vfray.parallel.distribute's devices on
    one context) must not set each other's."""
    key = (name, threading.get_ident())
    k = program._vfray_kernels.get(key)
    if k is None:
        import pyopencl as cl

        k = cl.Kernel(program, name)
        program._vfray_kernels[key] = k
    return k


def forget_thread() -> None:
    """Drop this thread's kernels (vfray.parallel.distribute's device threads end with their frame): their arguments
    would keep that frame's buffers alive, and a new thread's kernels are fetched anew."""
    me = threading.get_ident()
    for prog in _PROGRAMS.values():
        for key in [k for k in prog._vfray_kernels if k[1] == me]:
            del prog._vfray_kernels[key]


class Launcher:
    """Every enqueue and readback goes through here: one event per label,
    so `--stats` and the harness read device times."""

    def __init__(self, queue):
        self.queue = queue
        self.events: dict[str, list] = collections.defaultdict(list)
        self.counts: collections.Counter = collections.Counter()

    def _record(self, label: str, ev):
        self.events[label].append(ev)
        self.counts[label] += 1
        return ev

    def launch(self, label: str, kern, global_size, local_size, *args, wait_for=None):
        import pyopencl as cl

        gs = tuple(int(g) for g in np.atleast_1d(global_size))
        ls = None if local_size is None else tuple(int(x) for x in np.atleast_1d(local_size))
        if any(g == 0 for g in gs):
            return None
        kern.set_args(*args)
        return self._record(label, cl.enqueue_nd_range_kernel(self.queue, kern, gs, ls, wait_for=wait_for))

    def upload(self, label: str, buf, host, *, wait_for=None, is_blocking=False):
        """Host array -> device buffer (the array must stay alive until the copy has run)."""
        import pyopencl as cl

        return self._record(label, cl.enqueue_copy(self.queue, buf, host, wait_for=wait_for, is_blocking=is_blocking))

    def read(self, label: str, host, buf, *, wait_for=None, is_blocking=True):
        """Device buffer -> host array; blocking unless asked otherwise (then wait on the returned event)."""
        import pyopencl as cl

        return self._record(label, cl.enqueue_copy(self.queue, host, buf, wait_for=wait_for, is_blocking=is_blocking))

    def fill(self, label: str, buf, value, nbytes=None):
        import pyopencl as cl

        nbytes = nbytes if nbytes is not None else buf.size
        return self._record(label, cl.enqueue_fill_buffer(self.queue, buf, np.asarray(value), 0, nbytes))

    def device_seconds(self) -> dict[str, float]:
        """Summed device execution time per label (profiling events; waits for them)."""
        out = {}
        for label, evs in self.events.items():
            total = 0.0
            for ev in evs:
                ev.wait()
                total += (ev.profile.end - ev.profile.start) * 1e-9
            out[label] = total
        return out
