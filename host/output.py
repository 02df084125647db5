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


class ImageStreams:
    """The image outputs of one frame, fed band by band in row order (`write(row0, rows)`): the EXR and
    optionally the PNG preview, each written to a temporary file and renamed only when every row came.

    Used as a context manager; an exception inside it leaves no output file (nor a temporary)."""

    def __init__(self, exr, width: int, height: int, attributes: dict | None = None, png=None, extra=()):
        self.outputs = [(kind, path) for kind, path in (("EXR", exr), ("PNG", png)) if path]
        self.extra = tuple(extra)   # the EXR's channels beside RGBA: (name, vfray.exr.UINT or FLOAT)
        self.width, self.height, self.attributes = int(width), int(height), attributes
        self.row = 0
        self._writers: list = []
        self._stack = contextlib.ExitStack()

    def __enter__(self):
        from .exr import ScanlineWriter

        for kind, path in self.outputs:
            try:
                tmp = self._stack.enter_context(atomic_path(path))
                f = self._stack.enter_context(open(tmp, "wb"))
                w = (ScanlineWriter(f, self.width, self.height, self.attributes, self.extra) if kind == "EXR"
                     else PngWriter(f, self.width, self.height, self.attributes))
                self._writers.append((kind, path, w))
            except OSError as exc:
                self._abort(exc)
                raise OutputError(f"cannot write {kind}: {exc.strerror or exc}", str(path)) from None
            except BaseException as exc:
                self._abort(exc)
                raise
        return self

    def write(self, row0: int, rows: np.ndarray, extras: dict | None = None) -> None:
        """Rows row0 .. row0 + len(rows) of the (H, W, 4) float32 premultiplied RGBA image, and of the EXR's extra
        channels (EXTRAS: name -> (rows, W)); bands come in order."""
        if row0 != self.row:
            raise ValueError(f"band at row {row0}, expected row {self.row}")
        for kind, path, w in self._writers:
            try:
                w.write(rows, extras) if kind == "EXR" else w.write(rows)
            except OSError as exc:
                raise OutputError(f"cannot write {kind}: {exc.strerror or exc}", str(path)) from None
        self.row += len(rows)

    def __exit__(self, kind, exc, tb):
        if kind is not None:
            self._abort(exc)
            return False
        for k, path, w in self._writers:       # the EXR's offset table, the PNG's last IDAT
            try:
                w.close()
            except BaseException as e:
                self._abort(e)
                if isinstance(e, OSError):
                    raise OutputError(f"cannot write {k}: {e.strerror or e}", str(path)) from None
                raise
        try:
            self._stack.__exit__(None, None, None)   # close the files, rename the temporaries
        except OSError as e:
            raise OutputError(f"cannot write image: {e.strerror or e}", str(e.filename or "")) from None
        return False

    def _abort(self, exc: BaseException) -> None:
        """Close and remove every temporary: atomic_path sees the exception and renames nothing."""
        self._stack.__exit__(type(exc), exc, exc.__traceback__)


def write_exr(path, image: np.ndarray, attributes: dict | None = None, extras: dict | None = None) -> None:
    """(H, W, 4) float32 premultiplied RGBA, row 0 on top, ZIP-compressed scanlines (vfray.exr);
    string attributes are added to the header; EXTRAS (the AOVs: name -> (H, W) array) become channels of
    their own, FLOAT for float arrays and UINT for integer ones."""
    from .exr import FLOAT, UINT

    img = _check_image(image)
    extras = dict(extras or {})
    kinds = [(name, UINT if np.asarray(a).dtype.kind in "iu" else FLOAT) for name, a in extras.items()]
    with ImageStreams(path, img.shape[1], img.shape[0], attributes, extra=kinds) as out:
        out.write(0, img, extras)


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


# Pixels converted to sRGB per pass: the float temporaries of to_srgb8 stay a few MB.
PNG_SLICE_PIXELS = 1 << 18


def _png_chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)


class PngWriter:
    """An sRGB preview over black (8-bit RGB PNG) written to the binary file F in row order.

    An image that comes whole (one band: every in-memory image) is Pillow's to encode.  One that comes in
    bands (a frame beyond the memory budget) is deflated as it comes, as one stream of unfiltered rows in IDAT
    chunks: Pillow encodes only an image it holds whole, which a 16384² preview (1 GiB) would break."""

    def __init__(self, f, width: int, height: int, attributes=None):
        self.f, self.width, self.height, self.row = f, int(width), int(height), 0
        self.z = None

    def write(self, rows: np.ndarray) -> None:
        if self.row == 0 and len(rows) == self.height:
            from PIL import Image

            rgb = np.empty((self.height, self.width, 3), np.uint8)
            for k, part in self._slices(rows):
                rgb[k:k + len(part)] = part
            Image.fromarray(rgb).save(self.f, format="PNG", compress_level=6)
            self.row = self.height
            return
        if self.z is None:
            self.z = zlib.compressobj(6)
            self.f.write(b"\x89PNG\r\n\x1a\n"
                         + _png_chunk(b"IHDR", struct.pack(">IIBBBBB", self.width, self.height, 8, 2, 0, 0, 0)))
        for _, rgb in self._slices(rows):
            raw = np.concatenate([np.zeros((len(rgb), 1), np.uint8), rgb.reshape(len(rgb), 3 * self.width)], axis=1)
            self._idat(self.z.compress(raw.tobytes()))   # filter type 0 (None) per row
        self.row += len(rows)

    def _slices(self, rows: np.ndarray):
        """(first row, 8-bit sRGB rows) a few MB at a time: to_srgb8's float temporaries stay small."""
        step = max(1, PNG_SLICE_PIXELS // self.width)
        for k in range(0, len(rows), step):
            yield k, to_srgb8(rows[k:k + step])

    def _idat(self, data: bytes) -> None:
        if data:
            self.f.write(_png_chunk(b"IDAT", data))

    def close(self) -> None:
        if self.row != self.height:
            raise ValueError(f"{self.row} of the image's {self.height} rows written")
        if self.z is not None:
            self._idat(self.z.flush())
            self.f.write(_png_chunk(b"IEND", b""))


def write_png(path, image: np.ndarray) -> None:
    """An sRGB preview over black (8-bit RGB PNG) of an (H, W, 4) image."""
    img = _check_image(image)
    with ImageStreams(None, img.shape[1], img.shape[0], png=path) as out:
        out.write(0, img)


def _check_image(image) -> np.ndarray:
    img = np.ascontiguousarray(image, dtype=np.float32)
    if img.ndim != 3 or img.shape[2] != 4:
        raise ValueError(f"expected an (H, W, 4) image, got {img.shape}")
    return img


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
