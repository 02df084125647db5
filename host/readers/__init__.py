"""Mesh readers (PLOT3D, VTK XML .vts, SLAC NetCDF, HAVS .off, meshio formats) returning a raw tetrahedral `Mesh`."""

from __future__ import annotations

import os
import re

import contextlib
import io
import logging
import warnings

import numpy as np

from ..errors import InputError, MeshError
from .base import Mesh, check_readable, extension, scalars_from
from . import havs, plot3d, slac, vts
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
    return _load_meshio(source, ext)


def _known_other_format(ext: str) -> bool:
    import meshio

    return ext in vts.EXTENSIONS + slac.EXTENSIONS or ext in meshio.extension_to_filetypes


# ---------------------------------------------------------------------------------------------
# everything else through meshio

_SPLITTERS = {"tetra": (4, None), "hexahedron": (8, split_hexahedra), "wedge": (6, split_wedges), "pyramid": (5, split_pyramids)}
# meshio's higher-order volume cells list their corner nodes first (VTK / Gmsh convention).
_HIGHER_ORDER = re.compile(r"^(tetra|hexahedron|wedge|pyramid)(\d+)$")
_LAGRANGE = {
    "VTK_LAGRANGE_TETRAHEDRON": "tetra",
    "VTK_LAGRANGE_HEXAHEDRON": "hexahedron",
    "VTK_LAGRANGE_WEDGE": "wedge",
    "VTK_LAGRANGE_PYRAMID": "pyramid",
}
_IGNORABLE = re.compile(r"^(vertex|line\d*|triangle\d*|quad\d*|polygon\d*|VTK_LAGRANGE_(CURVE|TRIANGLE|QUADRILATERAL))$")


def _meshio_formats() -> str:
    import meshio

    ours = ", ".join(f"{k} ({'/'.join(v)})" for k, v in FORMATS.items())
    theirs = ", ".join(sorted(meshio.extension_to_filetypes))
    return f"ours: {ours}; meshio: {theirs}"


def _load_meshio(path: str, ext: str) -> Mesh:
    import meshio

    if ext not in meshio.extension_to_filetypes:
        raise InputError(f"unknown mesh format '{ext or '(no extension)'}'; supported: {_meshio_formats()}", path)
    # meshio.read() prints and calls sys.exit(1) when every candidate reader fails, so call the
    # readers one by one; corrupt input raises anything from ReadError to IndexError.
    from meshio._helpers import reader_map

    formats = meshio.extension_to_filetypes[ext]
    m, errors, notes = None, [], []
    for fmt in formats:
        # meshio prints its own warnings (and logs them); keep them for our one-line messages
        out, err = io.StringIO(), io.StringIO()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                logging.disable(logging.WARNING)
                try:
                    m = reader_map[fmt](path)
                finally:
                    logging.disable(logging.NOTSET)
            notes += [ln.strip() for ln in (out.getvalue() + err.getvalue()).splitlines() if ln.strip()]
            break
        except Exception as exc:
            msg = (str(exc).splitlines() or [""])[0][:200] or "the file is malformed"
            errors.append(f"{fmt}: {type(exc).__name__}: {msg}")
    if m is None:
        raise InputError(f"cannot read as {'/'.join(formats)} ({'; '.join(errors)})", path)
    points = np.asarray(m.points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise MeshError(f"points have shape {points.shape}; a volume mesh needs 3-D points", path)
    cells_in, split, linearised, ignored = {}, {}, {}, {}
    blocks, unsupported = [], []
    for block in m.cells:
        ctype, data = block.type, np.asarray(block.data)
        cells_in[ctype] = cells_in.get(ctype, 0) + len(data)
        base = ctype
        hm = _HIGHER_ORDER.match(ctype)
        if (hm and hm.group(1) in _SPLITTERS) or ctype in _LAGRANGE:
            base = hm.group(1) if hm else _LAGRANGE[ctype]
            linearised[ctype] = linearised.get(ctype, 0) + len(data)
        if base in _SPLITTERS:
            ncorner, splitter = _SPLITTERS[base]
            if data.ndim != 2 or data.shape[1] < ncorner:
                raise MeshError(f"{ctype} cells have {data.shape[-1]} nodes, expected at least {ncorner}", path)
            corners = data[:, :ncorner].astype(np.int64)
            if splitter is not None:
                split[base] = split.get(base, 0) + len(corners)
                corners = splitter(corners)
            blocks.append(corners)
        elif _IGNORABLE.match(ctype):
            ignored[ctype] = ignored.get(ctype, 0) + len(data)
        else:
            unsupported.append(ctype)
    if unsupported:
        raise MeshError(f"cell type {', '.join(sorted(set(unsupported)))} cannot be split into tetrahedra", path)
    if not blocks:
        found = ", ".join(f"{k}: {v}" for k, v in cells_in.items()) or "none"
        raise MeshError(f"no volume cells (tetra, hexahedron, wedge, pyramid); cells found: {found}", path)
    tets = np.concatenate(blocks) if len(blocks) > 1 else blocks[0]
    point_data, skipped = scalars_from(dict(m.point_data), len(points), skip_prefixes=("gmsh:",))
    info = {"format": "meshio", "cells_in": cells_in, "split": split}
    if linearised:
        info["linearised"] = linearised  # higher-order cells reduced to their corners: a visible change
    if ignored:
        info["ignored"] = ignored
    if skipped:
        info["skipped_point_data"] = skipped
    if notes:
        info["reader_notes"] = notes  # what meshio printed (e.g. cells it could not read)
    return Mesh(points, tets, point_data, path, info)
