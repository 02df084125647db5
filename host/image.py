"""A rendered frame (`vfray.Image`) and the arbitrary output variables (AOVs) a render adds when asked."""

from __future__ import annotations

import dataclasses
import io
import pathlib

import numpy as np

from . import output
from .errors import UsageError

# Arbitrary output variables a render adds when asked (`aov=`, `--aov`), and their EXR channels: depth (FLOAT:
# distance along the ray to the first entry into the mesh, from the eye, or from the eye's plane in orthographic
# views; +inf where no ray enters), steps (UINT: cell steps per pixel), fragments (UINT: entries into the mesh),
# hit (FLOAT: the same distance to the first opaque hit, an opaque isosurface or a surface; +inf where none).
AOVS = {"depth": "Z", "steps": "steps", "fragments": "fragments", "hit": "hit"}
FLOAT_AOVS = ("depth", "hit")


def aov_names(aov) -> tuple:
    """AOV (names, or a comma-separated string) checked: a tuple in AOVS' order."""
    names = [a.strip() for a in aov.split(",") if a.strip()] if isinstance(aov, str) else list(aov or ())
    bad = [a for a in names if a not in AOVS]
    if bad:
        raise UsageError(f"unknown AOV {', '.join(map(str, bad))}", f"valid: {', '.join(AOVS)}")
    return tuple(a for a in AOVS if a in names)


def exr_extras(aovs: dict | None, names) -> dict:
    """The EXR channels of the AOVs NAMES from a render's arrays (depth as float32 Z)."""
    if not names:
        return {}
    return {AOVS[a]: (np.asarray(aovs[a], np.float32) if a in FLOAT_AOVS else aovs[a]) for a in names}


@dataclasses.dataclass
class Image:
    """A rendered frame: `rgba` (H, W, 4) premultiplied RGBA, row 0 on top (float32; float64 with
    precision="double"), `stats` (what `--stats` writes) and the EXR header attributes it is saved with."""

    rgba: np.ndarray
    stats: dict
    attributes: dict = dataclasses.field(default_factory=dict)
    depth: np.ndarray | None = None       # (H, W) with aov "depth": see AOVS
    steps: np.ndarray | None = None       # (H, W) uint32 with aov "steps"
    fragments: np.ndarray | None = None   # (H, W) uint32 with aov "fragments"
    hit: np.ndarray | None = None         # (H, W) with aov "hit": see AOVS

    @property
    def aov(self) -> tuple:
        return tuple(a for a in AOVS if getattr(self, a) is not None)

    @property
    def width(self) -> int:
        return int(self.rgba.shape[1])

    @property
    def height(self) -> int:
        return int(self.rgba.shape[0])

    def save(self, path) -> None:
        """OpenEXR (.exr, float32 RGBA) or an sRGB PNG preview (.png), by the file's suffix; written whole or
        not at all."""
        suffix = pathlib.Path(path).suffix.lower()
        if suffix == ".exr":   # with the AOVs that were rendered as channels of their own
            output.write_exr(path, self.rgba, self.attributes, exr_extras(vars(self), self.aov))
        elif suffix == ".png":
            output.write_png(path, self.rgba)
        else:
            raise UsageError("an image is saved as .exr or .png", str(path))

    def to_bytes(self, kind: str) -> bytes:
        """The image as the bytes of an OpenEXR file ("exr": RGBA and the rendered AOVs) or of its sRGB PNG
        preview ("png"), made in memory (a download, a notebook): nothing is written to disk."""
        from .exr import FLOAT, UINT, ScanlineWriter

        buf = io.BytesIO()
        rgba = np.asarray(self.rgba, np.float32)
        if kind == "png":
            w = output.PngWriter(buf, self.width, self.height)
            w.write(rgba)
        elif kind == "exr":
            extras = exr_extras(vars(self), self.aov)
            kinds = [(name, UINT if np.asarray(a).dtype.kind in "iu" else FLOAT) for name, a in extras.items()]
            w = ScanlineWriter(buf, self.width, self.height, self.attributes, kinds)
            w.write(rgba, extras or None)
        else:
            raise UsageError("an image's bytes are an EXR or a PNG", repr(kind))
        w.close()
        return buf.getvalue()

    def _repr_png_(self) -> bytes:
        """The PNG preview, for Jupyter."""
        return self.to_bytes("png")

    def __repr__(self) -> str:
        return f"vfray.Image({self.width}x{self.height}, {self.stats.get('rays', 0)} rays)"
