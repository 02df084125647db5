"""Guards around VTK's readers, which trust their input.

VTK's messages are caught as text, header counts checked against the file size before VTK allocates them,
and the reading done in a forked child (stopped if it runs too long), so that a crash inside VTK is an error
line, not the end of the process."""

from __future__ import annotations

import faulthandler
import math
import os
import pickle
import re
import select
import signal
import tempfile
import time

from ..errors import InputError

__all__ = ["Messages", "check_claims", "isolated"]

_EXODUS = (".e", ".exo", ".ex2", ".exii", ".g", ".gen")


_ADDRESS = re.compile(r"^\S+ \(0x[0-9a-fA-F]+\): ")  # "vtkXMLDataParser (0x5591...): " before each message


class Messages:
    """Route VTK's error and warning output into a string while reading (VTK prints, it never raises)."""

    def __enter__(self):
        from vtkmodules.vtkCommonCore import vtkLogger, vtkOutputWindow, vtkStringOutputWindow

        self.prev = vtkOutputWindow.GetInstance()
        self.prev.Register(None)
        self.window = vtkStringOutputWindow()
        vtkOutputWindow.SetInstance(self.window)
        self.verbosity = vtkLogger.GetCurrentVerbosityCutoff()
        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)  # VTK also logs each message to stderr
        return self

    def __exit__(self, *exc):
        from vtkmodules.vtkCommonCore import vtkLogger, vtkOutputWindow

        vtkOutputWindow.SetInstance(self.prev)
        self.prev.UnRegister(None)
        vtkLogger.SetStderrVerbosity(self.verbosity)

    def lines(self) -> tuple[list, list]:
        """(errors, warnings): each message's text, without VTK's source line and object address."""
        errors, warnings = [], []
        text = self.window.GetOutput()
        if isinstance(text, bytes):  # a message quoting the file's own bytes
            text = text.decode("utf-8", "replace")
        for block in text.split("\n\n"):
            head, _, body = block.strip().partition("\n")
            text = _ADDRESS.sub("", body.strip().splitlines()[0] if body.strip() else head)
            text = "".join(c if c.isprintable() else "?" for c in text)[:300]
            if head.startswith("ERROR"):
                errors.append(text)
            elif "Warning" in head:
                warnings.append(text)
        return errors, warnings


# VTK allocates what a header claims before it reads (and aborts the process when that fails), so claims
# that no file of this size can hold are refused first: 4 bytes per item, compressed at most 10,000:1.
_RATIO = 10_000
_XML_COUNTS = re.compile(rb'(NumberOf(?:Points|Cells|Tuples|Components))\s*=\s*"\s*(\d+)')
# Each pattern opens with a literal, which the regex engine searches for fast: an optional prefix ahead of it
# made the search try every byte of a 4 MB header (0.1 s); "Whole" is read off the bytes before the match.
_XML_EXTENTS = re.compile(rb'Extent\s*=\s*"([^"]*)"')
_LEGACY_COUNTS = re.compile(rb"^(POINTS|CELLS|CELL_TYPES|POINT_DATA|CELL_DATA|OFFSETS|CONNECTIVITY|"
                            rb"POLYGONS|[XYZ]_COORDINATES|FACES|FACE_OFFSETS)[ \t]+(\d+)", re.M)
_LEGACY_DIMS = re.compile(rb"^(DIMENSIONS)[ \t]+(\d+)[ \t]+(\d+)[ \t]+(\d+)", re.M)
# A count is taken as at most 10^30 items: no file holds more, and Python's int() refuses strings of over
# 4,300 digits (and str() such ints), so a header of a million '9's is a claim like any other.
_HUGE = 10 ** 30


def _count(digits: bytes) -> int:
    return int(digits) if len(digits) <= 30 else _HUGE


def _header_claims(path: str, ext: str) -> list[tuple[int, str]]:
    """(items, what claims them) for every count in the header: 'NumberOfPoints at byte 120', ..."""
    if ext in _EXODUS:
        try:
            import netCDF4

            with netCDF4.Dataset(path) as nc:
                claims = [(len(d), f"dimension {k}") for k, d in nc.dimensions.items()]
                return claims + [(math.prod(v.shape), f"variable {k}") for k, v in nc.variables.items()]
        except Exception:  # not NetCDF at all: VTK's reader says what is wrong
            return []
    with open(path, "rb") as f:
        head = f.read(4 * 1024 * 1024)
    if ext == ".vtk":
        claims = [(_count(m[2]), f"{m[1].decode()} at byte {m.start()}") for m in _LEGACY_COUNTS.finditer(head)]
        return claims + [(math.prod(_count(d) for d in m.groups()[1:]), f"DIMENSIONS at byte {m.start()}")
                         for m in _LEGACY_DIMS.finditer(head)]
    head = head.split(b"<AppendedData", 1)[0]
    claims = [(_count(m[2]), f"{m[1].decode()} at byte {m.start()}") for m in _XML_COUNTS.finditer(head)]
    for m in _XML_EXTENTS.finditer(head):
        whole = head[max(m.start() - 5, 0):m.start()] == b"Whole"
        e = m[1].split()
        if len(e) == 6 and all(re.fullmatch(rb"[-+]?\d+", v) for v in e):
            e = [-_count(v[1:]) if v[:1] == b"-" else _count(v.lstrip(b"+")) for v in e]
            claims.append((math.prod(abs(e[2 * a + 1] - e[2 * a]) + 1 for a in range(3)),
                           f"{'WholeExtent' if whole else 'Extent'} at byte {m.start() - 5 * whole}"))
    return claims


def check_claims(path: str, ext: str) -> None:
    """Refuse a header whose counts cannot fit in the file, before VTK allocates them."""
    size = os.path.getsize(path)
    limit = _RATIO * size + 1_000_000
    claims = _header_claims(path, ext)
    big, what = max(claims, default=(0, ""))
    if 4 * big > limit:
        items = f"{big:,}" if big < _HUGE else "over 10^30"
        raise InputError(f"its header's {what} claims {items} items, which cannot fit in a {size:,}-byte file "
                         f"(corrupt header?)", path)


def _receive(rfd: int, pid: int, path: str):
    """The child's pickled answer, read until it closes the pipe; (data, 0) or (b"", seconds) if it takes longer
    than a reading of this file can (20 s, plus 10 s per MB), the child then killed."""
    limit = 20.0 + 10.0 * (os.path.getsize(path) if os.path.isfile(path) else 0) / 1e6  # a case.foam may be absent
    deadline = time.monotonic() + limit
    chunks = []
    with os.fdopen(rfd, "rb", buffering=0) as r:
        while True:
            left = deadline - time.monotonic()
            ready, _, _ = select.select([r], [], [], max(left, 0.0))
            if not ready:
                os.kill(pid, signal.SIGKILL)
                return b"", limit
            chunk = r.read(1 << 20)
            if not chunk:
                return b"".join(chunks), 0
            chunks.append(chunk)


def isolated(fn, *args, who: str = "VTK's reader"):
    """fn(*args) in a forked child: its result or exception comes back pickled; a crash becomes InputError
    naming WHO crashed."""
    path = args[0]
    rfd, wfd = os.pipe()
    with tempfile.TemporaryFile() as log:
        pid = os.fork()
        if pid == 0:  # the child: never returns
            status = 0
            try:
                faulthandler.disable()  # a crash is reported by the parent, not as a traceback dump
                os.close(rfd)
                os.dup2(log.fileno(), 1)  # the Exodus library prints to stderr itself
                os.dup2(log.fileno(), 2)
                try:
                    out = ("ok", fn(*args))
                except Exception as exc:
                    out = ("err", exc)
                data = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
                with os.fdopen(wfd, "wb") as w:
                    w.write(data)
            except BaseException:
                status = 1
            finally:
                os._exit(status)
        os.close(wfd)
        data, timed_out = _receive(rfd, pid, path)
        _, status = os.waitpid(pid, 0)
        if timed_out:
            raise InputError(f"{who} did not finish in {timed_out:.0f} s and was stopped; the file is "
                             f"probably corrupt (a header that sends it round in a loop)", path)
        if not data or not os.WIFEXITED(status) or os.WEXITSTATUS(status) != 0:
            log.seek(0)
            said = [ln.strip() for ln in log.read().decode("utf-8", "replace").splitlines() if ln.strip()]
            how = (f"signal {os.WTERMSIG(status)}" if os.WIFSIGNALED(status) else f"exit {os.WEXITSTATUS(status)}")
            last = "".join(c if c.isprintable() else "?" for c in said[-1])[:200] if said else "no message"
            raise InputError(f"{who} crashed on the file ({how}: {last}); it is corrupt or not what its "
                             f"name says", path)
    kind, value = pickle.loads(data)
    if kind == "err":
        raise value
    return value
