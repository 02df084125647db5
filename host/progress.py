"""A one-line progress bar on stderr, shown only on a terminal and only for work that takes a while."""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, label: str, total: int, *, enabled: bool | None = None, delay: float = 0.5, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = (self.stream.isatty() if hasattr(self.stream, "isatty") else False) if enabled is None else enabled
        self.label, self.total, self.delay = label, max(int(total), 1), delay
        self.t0 = time.perf_counter()
        self.shown = False

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        if el < self.delay and done < self.total:
            return
        frac = min(done / self.total, 1.0)
        bar = "#" * int(30 * frac)
        self.stream.write(f"\rvfray: {self.label} [{bar:<30}] {done}/{self.total} {el:6.1f} s")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


QUIET = False  # set by the command line's --quiet


def wait_events(label: str, events) -> None:
    """Wait for EVENTS in order, showing progress when that takes long (launch by launch)."""
    events = [e for e in events if e is not None]
    bar = Progress(label, len(events), enabled=False if QUIET else None)
    for k, ev in enumerate(events, 1):
        ev.wait()
        bar.update(k)
    bar.close()
