"""A one-line progress bar on stderr, shown only on a terminal and only for work that takes a while."""

from __future__ import annotations

import sys
import time


class Progress:
    """`vfray: LABEL [####    ] done/total  elapsed s  TEXT` redrawn in place with `\\r`.

    `enabled` (default: the stream is a terminal) draws the bar; with `notes`, `note` writes whole
    lines instead when the bar is not drawn (for logs).  `delay` hides work that ends quickly."""

    def __init__(self, label: str, total: int, *, enabled: bool | None = None, delay: float = 0.5, stream=None,
                 notes: bool = False):
        self.stream = stream or sys.stderr
        self.enabled = ((self.stream.isatty() if hasattr(self.stream, "isatty") else False)
                        if enabled is None else enabled)
        self.label, self.total, self.delay, self.notes = label, max(int(total), 1), delay, notes
        self.t0 = time.perf_counter()
        self.done, self.text, self.width = 0, "", 0
        self.shown = False

    def update(self, done: int | None = None, text: str | None = None) -> None:
        """Redraw with DONE items finished (default: as counted by `step`); TEXT names the item at work."""
        if done is not None:
            self.done = done
        if text is not None:
            self.text = text
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        if el < self.delay and self.done < self.total:
            return
        frac = min(self.done / self.total, 1.0)
        bar = "#" * int(30 * frac)
        line = (f"vfray: {self.label} [{bar:<30}] {self.done}/{self.total} {el:6.1f} s"
                + (f"  {self.text}" if self.text else ""))
        self.stream.write("\r" + line.ljust(self.width))
        self.stream.flush()
        self.width = len(line)
        self.shown = True

    def step(self, n: int = 1) -> None:
        """Count N more items finished (drawn at the next `update`)."""
        self.done += n

    def note(self, text: str) -> None:
        """A whole line, for logs when the bar is not drawn."""
        if self.notes and not self.enabled:
            self.stream.write(f"vfray: {self.label} [{self.done}/{self.total}] {text} "
                              f"({time.perf_counter() - self.t0:.0f} s)\n")
            self.stream.flush()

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
