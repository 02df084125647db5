"""Deprecated: the mesh's boundary and walls are vfray.walls (this name goes in the next release)."""

import warnings

from .walls import *  # noqa: F401,F403

warnings.warn("vfray.surface is now vfray.walls; the old name goes in the next release", DeprecationWarning,
              stacklevel=2)
