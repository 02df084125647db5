"""Image output: OpenEXR (float32 RGBA, premultiplied) and an sRGB PNG preview, each written whole or not at all."""

from __future__ import annotations

import contextlib
import os
import pathlib
import struct
import tempfile
import zlib

import numpy as np

from .errors import OutputError


def check_writable(path) -> pathlib.Path:
    """Fail before any rendering if PATH cannot be written."""
    path = pathlib.Path(path)
    parent = path.parent if str(path.parent) else pathlib.Path(".")
    if path.is_dir():
        raise OutputError("output path is a directory", str(path))
    if not parent.is_dir():
        raise OutputError("output folder does not exist", str(parent))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError("output folder is not writable", str(parent))
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError("output file is not writable", str(path))
    return path


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside PATH; rename it onto PATH only if the block succeeds."""
    path = pathlib.Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix or ".tmp", dir=path.parent or ".")
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_exr(path, image: np.ndarray, attributes: dict | None = None) -> None:
    """(H, W, 4) float32 premultiplied RGBA, row 0 on top, ZIP-compressed; string attributes are added to the header."""
    import OpenEXR

    img = np.ascontiguousarray(image, dtype=np.float32)
    if img.ndim != 3 or img.shape[2] != 4:
        raise ValueError(f"expected an (H, W, 4) image, got {img.shape}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for k, v in (attributes or {}).items():
        header[k] = str(v)
    try:
        with atomic_path(path) as tmp:
            with OpenEXR.File(header, {"RGBA": img}) as f:
                f.write(tmp)
    except OSError as exc:
        raise OutputError(f"cannot write EXR: {exc.strerror or exc}", str(path)) from None


def read_exr(path) -> np.ndarray:
    """(H, W, 4) float32 RGBA of an EXR written by write_exr (or any RGBA EXR)."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        ch = f.channels()
        if "RGBA" in ch:
            return np.asarray(ch["RGBA"].pixels, dtype=np.float32)
        return np.stack([np.asarray(ch[c].pixels, dtype=np.float32) for c in "RGBA"], axis=-1)


def to_srgb8(image: np.ndarray) -> np.ndarray:
    """Premultiplied linear RGBA over black -> 8-bit sRGB RGB."""
    c = np.clip(np.nan_to_num(image[..., :3], nan=0.0), 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return np.round(s * 255).astype(np.uint8)


def write_png(path, image: np.ndarray) -> None:
    """An sRGB preview over black (8-bit RGB PNG; written with zlib, no imaging library needed)."""
    rgb = to_srgb8(image)
    h, w, _ = rgb.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rgb.reshape(h, 3 * w)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    try:
        with atomic_path(path) as tmp:
            pathlib.Path(tmp).write_bytes(png)
    except OSError as exc:
        raise OutputError(f"cannot write PNG: {exc.strerror or exc}", str(path)) from None


def write_json(path, data: dict) -> None:
    import json

    try:
        with atomic_path(path) as tmp:
            pathlib.Path(tmp).write_text(json.dumps(data, indent=2, default=_json_default) + "\n")
    except OSError as exc:
        raise OutputError(f"cannot write JSON: {exc.strerror or exc}", str(path)) from None


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)
