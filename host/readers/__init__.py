"""Mesh readers returning a raw tetrahedral `Mesh`: `load` picks the reader by extension, one module per format."""

from __future__ import annotations

import os

from ..errors import InputError
from . import havs, meshio_reader, plot3d, slac, vts
from .base import Mesh, check_readable, extension
from .cells import split_hexahedra, split_pyramids, split_structured, split_wedges

__all__ = ["Mesh", "load", "split_structured", "split_hexahedra", "split_wedges", "split_pyramids", "FORMATS"]

# Formats read here rather than by meshio; meshio cannot read .vts, the SLAC tables or the HAVS tet .off.
FORMATS = {
    "plot3d": plot3d.EXTENSIONS,
    "vts": vts.EXTENSIONS,
    "slac-netcdf": slac.EXTENSIONS,
    "havs-off": havs.EXTENSIONS,
}


def load(path, *, q=None, mode=None) -> Mesh:
    """Read a mesh file; `q` is a PLOT3D solution file, `mode` a SLAC Omega3P mode file."""
    source = os.fspath(path)
    check_readable(source)
    ext = extension(source)
    if q is not None and ext not in plot3d.EXTENSIONS and _known_other_format(ext):
        raise InputError(f"q= is for PLOT3D grids ({'/'.join(plot3d.EXTENSIONS)}), not '{ext}'", source)
    if q is not None or ext in plot3d.EXTENSIONS:  # a q file makes any other name a PLOT3D grid
        if mode is not None:
            raise InputError("mode= is for SLAC NetCDF meshes, not PLOT3D", source)
        return plot3d.read(source, None if q is None else os.fspath(q))
    if mode is not None and ext not in slac.EXTENSIONS:
        raise InputError(f"mode= is for SLAC NetCDF meshes ({'/'.join(slac.EXTENSIONS)}), not '{ext}'", source)
    if ext in vts.EXTENSIONS:
        return vts.read(source)
    if ext in slac.EXTENSIONS:
        return slac.read(source, None if mode is None else os.fspath(mode))
    if ext in havs.EXTENSIONS and havs.is_havs(source):  # other .off files are meshio's surfaces
        return havs.read(source)
    if ext not in meshio_reader.extensions():
        raise InputError(f"unknown mesh format '{ext or '(no extension)'}'; supported: {_supported()}", source)
    return meshio_reader.read(source, ext)


def _known_other_format(ext: str) -> bool:
    return ext in vts.EXTENSIONS + slac.EXTENSIONS or ext in meshio_reader.extensions()


def _supported() -> str:
    ours = ", ".join(f"{k} ({'/'.join(v)})" for k, v in FORMATS.items())
    theirs = ", ".join(sorted(meshio_reader.extensions()))
    return f"ours: {ours}; meshio: {theirs}"
