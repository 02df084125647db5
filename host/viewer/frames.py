"""The viewer's frame source: one render thread over a vfray.Renderer. The latest request wins (requests made
while a frame renders merge into one); while the user interacts, coarse frames sized so that one takes about
TARGET_S; after QUIET_S without a request, the full frame. A full frame a new request overtakes is dropped, not
shown. A render error is reported (on_error) and the thread keeps serving; stop() joins it."""

from __future__ import annotations

import dataclasses
import math
import threading
import time

import numpy as np

from ..output import to_srgb8
from ..parallel.runner import FrameCancelled
from .state import resized

TARGET_S = 0.08      # an interactive frame's time the coarse scale aims at
QUIET_S = 0.12       # no request this long after an interactive frame: the full frame
MAX_SCALE = 8        # the coarsest frame: one ray per MAX_SCALE x MAX_SCALE pixels


@dataclasses.dataclass
class Frame:
    """A frame to show: RGB (H, W, 3) uint8 sRGB over black at the requested size, the SCALE it was traced at
    (1: full, exact), the state VERSION it shows, its render seconds and the Renderer's stats."""

    rgb: np.ndarray
    scale: int
    version: int
    seconds: float
    stats: dict
    rgba: np.ndarray | None = None   # the full frame's premultiplied RGBA (what "save" writes)

    @property
    def full(self) -> bool:
        return self.scale == 1


class FrameSource:
    """Frames of SNAPSHOT() — a callable returning (version, renderer, camera, tf, options), taken under the
    caller's lock: the renderer travels with the options it renders (a precision switch replaces both) —
    rendered on one thread; ON_FRAME(Frame) and ON_ERROR(message) are called from that thread."""

    def __init__(self, snapshot, on_frame, on_error, *, target_s: float = TARGET_S, quiet_s: float = QUIET_S):
        self.snapshot, self.on_frame, self.on_error = snapshot, on_frame, on_error
        self.target_s, self.quiet_s = target_s, quiet_s
        self.scale = 2   # the coarse scale, adapted to the last interactive frame's time
        self._cv = threading.Condition()
        self._pending = None   # None, "interactive" or "full": what the next frame is
        self._requested_at = 0.0
        self._stopping = False
        self._busy = False   # a frame is rendering
        self.frames = 0
        self.last: Frame | None = None
        self._thread = threading.Thread(target=self._run, name="vfray-view-frames", daemon=True)
        self._thread.start()

    def request(self, interactive: bool = False) -> None:
        """Ask for a frame of the newest state: coarse while INTERACTIVE, then the full one."""
        with self._cv:
            if interactive or self._pending is None:
                self._pending = "interactive" if interactive else "full"
            self._requested_at = time.monotonic()
            self._cv.notify()

    def stop(self, timeout: float = 10.0) -> None:
        """End the thread after the frame it renders (if any); returns when it has ended."""
        with self._cv:
            self._stopping = True
            self._cv.notify()
        self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def idle(self, timeout: float = 30.0) -> bool:
        """Wait until no frame is pending or rendering (tests, the bench); False on TIMEOUT."""
        end = time.monotonic() + timeout
        with self._cv:
            while self._pending is not None or self._busy:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cv.wait(min(left, 0.05))
        return True

    def _next(self):
        """The next job ("interactive" or "full"), or None to stop: a full frame waits for QUIET_S of quiet."""
        with self._cv:
            while True:
                if self._stopping:
                    return None
                if self._pending == "interactive":
                    self._pending = "full"
                    self._busy = True
                    return "interactive"
                if self._pending == "full":
                    wait = self._requested_at + self.quiet_s - time.monotonic()
                    if wait <= 0:
                        self._pending = None
                        self._busy = True
                        return "full"
                    self._cv.wait(wait)
                    continue
                self._cv.wait()

    def _overtaken(self) -> bool:
        with self._cv:
            return self._pending == "interactive" or self._stopping

    def _run(self) -> None:
        while (job := self._next()) is not None:
            try:
                frame = self._render(job == "interactive")
                if frame is not None and not (frame.full and self._overtaken()):
                    self.frames += 1
                    self.last = frame
                    self.on_frame(frame)
            except Exception as exc:   # a render error is shown and the thread goes on serving
                self.on_error(f"{type(exc).__name__}: {exc}".splitlines()[0])
            finally:
                with self._cv:
                    self._busy = False
                    self._cv.notify_all()

    def _render(self, interactive: bool) -> Frame | None:
        version, renderer, camera, tf, options = self.snapshot()
        k = self.scale if interactive else 1
        W, H = camera.width, camera.height
        cam = resized(camera, math.ceil(W / k), math.ceil(H / k)) if k > 1 else camera
        t0 = time.perf_counter()
        try:   # a full frame stops between bands when the user moves again
            img = renderer.render(cam, tf, options=options, cancel=None if interactive else self._overtaken)
        except FrameCancelled:
            return None
        seconds = time.perf_counter() - t0
        if interactive:   # the next coarse scale: pixels in proportion to the time left to the target
            self.scale = int(min(MAX_SCALE, max(1, math.ceil(k * math.sqrt(seconds / self.target_s)))))
        rgb = to_srgb8(img.rgba)
        if k > 1:   # each coarse pixel shown as a k x k block (NumPy, no loop over pixels)
            rgb = np.repeat(np.repeat(rgb, k, axis=0), k, axis=1)[:H, :W]
        return Frame(np.ascontiguousarray(rgb), k, version, seconds, img.stats, img.rgba if k == 1 else None)
