"""Every other format through meshio (.vtu, .vtk, .msh, ...): tets as read, hexahedra/wedges/pyramids split,
surfaces ignored."""

from __future__ import annotations

import contextlib
import io
import logging
import re
import warnings

import numpy as np

from ..errors import InputError, MeshError
from .base import Mesh, scalars_from
from .cells import split_hexahedra, split_pyramids, split_wedges

_SPLITTERS = {"tetra": (4, None), "hexahedron": (8, split_hexahedra), "wedge": (6, split_wedges),
              "pyramid": (5, split_pyramids)}
# meshio's higher-order volume cells list their corner nodes first (VTK / Gmsh convention).
_HIGHER_ORDER = re.compile(r"^(tetra|hexahedron|wedge|pyramid)(\d+)$")
_LAGRANGE = {
    "VTK_LAGRANGE_TETRAHEDRON": "tetra",
    "VTK_LAGRANGE_HEXAHEDRON": "hexahedron",
    "VTK_LAGRANGE_WEDGE": "wedge",
    "VTK_LAGRANGE_PYRAMID": "pyramid",
}
_IGNORABLE = re.compile(
    r"^(vertex|line\d*|triangle\d*|quad\d*|polygon\d*|VTK_LAGRANGE_(CURVE|TRIANGLE|QUADRILATERAL))$"
)


def extensions() -> dict:
    """meshio's public table {extension: [file types]}, e.g. '.msh': ['ansys', 'gmsh']."""
    import meshio  # on first use (about 0.1 s): commands that read no meshio file never pay for it

    return meshio.extension_to_filetypes


def _reader_table() -> dict:
    """meshio's {file type: reader(path) -> meshio.Mesh}: the one use of meshio's private API.

    meshio.read() catches only ReadError, prints it, and calls sys.exit(1) once every candidate
    file type has failed, so read() calls the readers itself, from the private dict
    meshio._helpers.reader_map. setup.cfg keeps meshio below 5.4 for it (5.3.x has the table as
    used here) and tests/test_readers.py fails loudly if the table moves or changes shape.
    """
    from meshio._helpers import reader_map

    return reader_map


def read(path: str, ext: str) -> Mesh:
    """A file of one of meshio's formats (`ext` is in extensions()), its volume cells split into tets."""
    formats = extensions()[ext]
    # Each candidate file type in turn, as meshio.read() would; corrupt input raises anything from
    # ReadError to IndexError, and a write-only file type (.svg) has no reader: KeyError. The table
    # itself is fetched outside the loop, so if it moves that fails loudly, not as "cannot read".
    readers = _reader_table()
    m, errors, notes = None, [], []
    for fmt in formats:
        # meshio prints its own warnings (and logs them); keep them for our one-line messages
        out, err = io.StringIO(), io.StringIO()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                logging.disable(logging.WARNING)
                try:
                    m = readers[fmt](path)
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
