"""A GIF or an MP4 (H.264) assembled from PNG frames through imageio (the optional `movie` extra)."""

from __future__ import annotations

import os
import pathlib

import numpy as np

from . import output
from .errors import OutputError, UsageError

DEFAULT_FPS = 24.0
EXTRA_HINT = "pip install 'vfray[movie]'"
# what each kind needs beside imageio: the MP4 encoder is the ffmpeg binary that imageio-ffmpeg ships (~30 MB)
KINDS = {"gif": ("imageio",), "mp4": ("imageio", "imageio_ffmpeg")}


def check(kind: str, path, fps: float, folder=None) -> pathlib.Path:
    """Fail before any frame is rendered: an unknown KIND, a bad FPS, a PATH that cannot be written (unless it
    lies in FOLDER, which the frames' writer is yet to make), or the modules the kind needs missing."""
    import importlib

    if kind not in KINDS:
        raise UsageError(f"unknown movie kind {kind!r}", f"valid: {', '.join(KINDS)}")
    if not (np.isfinite(fps) and fps > 0):
        raise UsageError("fps must be a positive number", str(fps))
    path = pathlib.Path(path)
    if folder is None or os.path.abspath(path.parent) != os.path.abspath(folder) or pathlib.Path(folder).is_dir():
        output.check_writable(path)
    for module in KINDS[kind]:
        try:
            importlib.import_module(module)
        except ImportError:
            raise OutputError(f"writing {kind.upper()} needs {module.replace('_', '-')}: {EXTRA_HINT}",
                              str(path)) from None
    return path


def _frames(pngs):
    """The PNG files' pixels as (H, W, 3) uint8, one at a time (an MP4 never holds them all)."""
    import imageio.v3 as iio

    for p in pngs:
        yield np.asarray(iio.imread(p))[..., :3]


def write_gif(path, pngs, fps: float = DEFAULT_FPS) -> None:
    """PNGS (the frames' files, in order) as a GIF that loops forever at FPS frames per second, written whole
    or not at all. Pillow quantises each frame to 256 colours, and merges a frame identical to the one before
    into it (the durations add up: the GIF plays as long)."""
    import imageio.v3 as iio

    path = check("gif", path, fps)
    frames = np.stack(list(_frames(pngs)))   # Pillow's GIF encoder takes the whole sequence
    try:
        with output.atomic_path(path) as tmp:
            iio.imwrite(tmp, frames, extension=".gif", duration=1000.0 / fps, loop=0)
    except OSError as exc:
        raise OutputError(f"cannot write GIF: {exc.strerror or exc}", str(path)) from None


def write_mp4(path, pngs, fps: float = DEFAULT_FPS) -> None:
    """PNGS (the frames' files, in order) as an H.264 MP4 (yuv420p, which players expect) at FPS, written whole
    or not at all. yuv420p needs even sizes: an odd width or height gets one black column or row on the right or
    at the bottom (the frames' background is black)."""
    import imageio.v2 as iio2

    path = check("mp4", path, fps)
    pngs = list(pngs)
    if not pngs:
        raise UsageError("an MP4 needs at least one frame", str(path))
    try:
        with output.atomic_path(path) as tmp:
            # macro_block_size=1: imageio would otherwise resize every frame to a multiple of 16
            w = iio2.get_writer(tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p",
                                macro_block_size=1)
            try:
                for rgb in _frames(pngs):
                    h, wd = rgb.shape[:2]
                    w.append_data(np.pad(rgb, ((0, h % 2), (0, wd % 2), (0, 0))))
            finally:
                w.close()
    except OSError as exc:
        raise OutputError(f"cannot write MP4: {exc.strerror or exc}", str(path)) from None


WRITERS = {"gif": write_gif, "mp4": write_mp4}
