"""Progress on long work: a tqdm bar (one line on a terminal, a widget in a notebook), shown only for work
that takes a while and never when the output is not a terminal (a log, a pipe, CI)."""

from __future__ import annotations

import sys
import time


def _notebook() -> bool:
    """In a Jupyter kernel (where stderr is no terminal but a bar is wanted): tqdm.auto picks its widget."""
    shell = sys.modules.get("IPython")
    try:
        ip = shell.get_ipython() if shell else None
    except Exception:   # an IPython too old or half-imported: no notebook bar
        return False
    return ip is not None and type(ip).__name__ == "ZMQInteractiveShell"


class Progress:
    """`vfray: LABEL  42%|#####     | done/total [elapsed<left, TEXT]`, tqdm's line redrawn in place.

    `enabled` (default: the stream is a terminal, or the code runs in a notebook) draws the bar; with `notes`,
    `note` writes whole lines instead when the bar is not drawn (for logs).  `delay` hides work that ends
    quickly."""

    def __init__(self, label: str, total: int, *, enabled: bool | None = None, delay: float = 0.5, stream=None,
                 notes: bool = False, unit: str = "items"):
        self.stream = stream or sys.stderr
        notebook = stream is None and _notebook()
        if enabled is None:
            enabled = notebook or (self.stream.isatty() if hasattr(self.stream, "isatty") else False)
        self.enabled, self.label, self.notes = enabled, label, notes
        self.total, self.done, self.t0 = max(int(total), 1), 0, time.perf_counter()
        self._bar = None
        if enabled:
            if notebook:
                from tqdm.auto import tqdm
            else:
                from tqdm import tqdm
            self._bar = tqdm(total=self.total, desc=f"vfray: {label}", file=self.stream, delay=delay,
                             dynamic_ncols=True, unit=f" {unit}")

    def update(self, done: int | None = None, text: str | None = None) -> None:
        """Redraw with DONE items finished (default: as counted by `step`); TEXT names the item at work."""
        if done is not None:
            self.done = done
        if self._bar is None:
            return
        if text is not None:
            self._bar.set_postfix_str(text, refresh=False)
        self._bar.update(min(self.done, self.total) - self._bar.n)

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
        if self._bar is not None:
            self._bar.close()
            self._bar = None


QUIET = False  # set by the command line's --quiet


def wait_events(label: str, events) -> None:
    """Wait for EVENTS in order, showing progress when that takes long (launch by launch)."""
    events = [e for e in events if e is not None]
    bar = Progress(label, len(events), enabled=False if QUIET else None, unit="launches")
    for k, ev in enumerate(events, 1):
        ev.wait()
        bar.update(k)
    bar.close()
