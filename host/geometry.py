"""Deprecated: opaque surfaces in the volume are vfray.surfaces (this name goes in the next release)."""

import warnings

from .surfaces import DEFAULT_COLOR, DeviceSurface, Surface, as_surface, read  # noqa: F401

warnings.warn("vfray.geometry is now vfray.surfaces; the old name goes in the next release", DeprecationWarning,
              stacklevel=2)
