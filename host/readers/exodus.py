"""Exodus II (.e, .exo, .ex2, .exii, .g, .gen) without VTK: read here through netCDF4, block by block.

meshio 5.3 raises on a file whose blocks are not all volume cells of known types (a BAR, TRUSS or SPHERE block
beside the hexahedra) and knows only .e/.exo/.ex2, while Exodus meshes are as often named .g or .gen. Here
each element block is read on its own: volume blocks are kept, the others reported as dropped with the
reason (info['dropped']), and nodal variables come from the time step asked for (default: the last).
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import InputError, MeshError
from . import netcdf3
from .base import MeshData, cell_arrays_to_tets, scalars_from
from .volume import Cells, tetrahedralize

EXTENSIONS = (".e", ".exo", ".ex2", ".exii", ".g", ".gen")
# Exodus element type (its first letters) and node count -> VTK cell type
_VOLUME = {("TET", 4): 10, ("TET", 10): 24, ("HEX", 8): 12, ("HEX", 20): 25, ("HEX", 27): 29,
           ("WEDGE", 6): 13, ("WEDGE", 15): 26, ("PYRAMID", 5): 14, ("PYRAMID", 13): 27}
_CORNERS = {"TET": (10, 4), "HEX": (12, 8), "WEDGE": (13, 6), "PYRAMID": (14, 5)}
# Exodus II numbers the nodes of these unlike VTK: VTK node i is Exodus node EXODUS_TO_VTK[type][i] (as
# vtkExodusIIReader reorders them; tests/test_readers_vtk.py checks it).
EXODUS_TO_VTK = {
    25: [*range(12), 16, 17, 18, 19, 12, 13, 14, 15],  # HEX20: the vertical edges come before the top ones
    29: [*range(12), 16, 17, 18, 19, 12, 13, 14, 15, 23, 24, 25, 26, 21, 22, 20],  # HEX27
    26: [*range(9), 12, 13, 14, 9, 10, 11],  # WEDGE15
}
# Component suffixes Exodus writers give a vector's variables: disp_x, disp_y, disp_z (or dispX, ...)
_COMPONENT = re.compile(r"^(.*?)_?([xyzXYZ])$")


def vector_name(name: str) -> str:
    """The one name a vector of Exodus variables has on both paths: 'disp' for disp_x/_y/_z (VTK's reader
    calls it 'disp_', meshio 'disp')."""
    return name[:-1] if name.endswith("_") and len(name) > 1 else name


def _names(nc, var: str) -> list:
    import netCDF4

    if var not in nc.variables:
        return []
    return [str(x).strip() for x in netCDF4.chartostring(nc.variables[var][:])]


def _vectors(names: list) -> list:
    """[(name, [variable indices])]: scalars alone, x/y(/z) triples joined under their base name."""
    groups: dict = {}
    for i, n in enumerate(names):
        m = _COMPONENT.match(n)
        if m and m.group(1):
            groups.setdefault(m.group(1), {})[m.group(2).lower()] = i
    out, used = [], set()
    for base, comps in groups.items():
        axes = "xyz" if "z" in comps else "xy"
        if set(comps) == set(axes):
            out.append((vector_name(base), [comps[a] for a in axes]))
            used.update(comps.values())
    return [(n, [i]) for i, n in enumerate(names) if i not in used] + out


def read(path: str, time_step: int | None = None) -> MeshData:
    import netCDF4

    netcdf3.check_complete(path)
    try:
        nc = netCDF4.Dataset(path)
    except OSError as exc:
        raise InputError(f"not an Exodus II (NetCDF) file ({exc})", path) from exc
    with nc:
        return _read(nc, path, time_step)


def _read(nc, path: str, time_step: int | None) -> MeshData:
    dims = nc.dimensions
    ndim = len(dims["num_dim"]) if "num_dim" in dims else 3
    if "coordx" in nc.variables:
        axes = [np.asarray(nc.variables[f"coord{a}"][:], np.float64) for a in "xyz"[:ndim]]
    elif "coord" in nc.variables:
        axes = list(np.asarray(nc.variables["coord"][:], np.float64))
    else:
        raise InputError("no node coordinates (coordx or coord) in the file", path)
    n = len(axes[0])
    points = np.zeros((n, 3))
    points[:, :ndim] = np.column_stack(axes)
    nblk = len(dims["num_el_blk"]) if "num_el_blk" in dims else 0
    names = _names(nc, "eb_names")
    cells, report, dropped, kept = Cells(), [], [], []
    first = 0
    for b in range(1, nblk + 1):
        var = nc.variables.get(f"connect{b}")
        label = f"block {b}" + (f" ({names[b - 1]})" if b - 1 < len(names) and names[b - 1] else "")
        if var is None or var.ndim != 2 or var.shape[0] == 0:
            dropped.append({"part": label, "cells": 0, "reason": "empty block"})
            continue
        etype = str(getattr(var, "elem_type", "?")).upper()
        ncell, nodes = var.shape
        report.append({"part": label, "type": etype, "cells": {etype: ncell}, "declared": {"num_el_in_blk": ncell}})
        kind = next((k for k in _CORNERS if etype.startswith(k)), None)
        vtype = _VOLUME.get((kind, nodes))
        conn = np.asarray(var[:], np.int64) - 1
        if kind is None or ndim != 3:
            why = "2-D mesh" if ndim != 3 else "not a volume element"
            dropped.append({"part": label, "cells": ncell, "reason": f"{etype} ({why})"})
            first += ncell
            continue
        if vtype is None:  # e.g. TETRA14/15: no node order known here, corners only
            vtype, corner = _CORNERS[kind]
            conn = conn[:, :corner]
            dropped.append({"part": label, "cells": 0, "reason": f"{etype}: corners only, other nodes' data dropped"})
        elif vtype in EXODUS_TO_VTK:
            conn = conn[:, EXODUS_TO_VTK[vtype]]
        if conn.size and (conn.min() < 0 or conn.max() >= n):
            raise InputError(f"{label} names node {int(conn.max()) + 1} of {n}", path)
        cells.blocks.append((vtype, conn))
        cells.block_ids.append(np.arange(first, first + ncell))
        kept.append((b, ncell))
        first += ncell
    if not kept:
        what = ", ".join(f"{d['part']}: {d['reason']}" for d in dropped) or "no element blocks"
        raise MeshError(f"a surface-only mesh ({what}): no volume element blocks to render", path)
    # cell ids over the kept blocks only, so that cell data (kept blocks, in order) lines up with them
    start = np.cumsum([0] + [k for _, k in kept])
    cells.block_ids = [np.arange(start[i], start[i + 1]) for i in range(len(kept))]
    k, steps = _step(nc, path, time_step)
    point_arrays = _nodal(nc, k, n)
    points, tets, point_arrays, cinfo = tetrahedralize(points, point_arrays, cells, path)
    tet_cell = cinfo.pop("tet_cell")
    vectors, cell_vectors, info = {}, {}, {"format": "exodus", **cinfo, **steps, "read": report}
    point_data, skipped = scalars_from(point_arrays, len(points), vectors=vectors)
    cell_data = cell_arrays_to_tets(_elemental(nc, k, kept, dropped), int(start[-1]), tet_cell, info,
                                    vectors=cell_vectors)
    if skipped:
        info["skipped_point_data"] = skipped
    if dropped:
        info["dropped"] = dropped
    info["element_blocks"] = len(kept)
    return MeshData(points, tets, point_data, path, info, cell_data, tet_cell, vectors, cell_vectors)


def _step(nc, path: str, time_step: int | None):
    nsteps = len(nc.dimensions["time_step"]) if "time_step" in nc.dimensions else 0
    if nsteps == 0:
        if time_step is not None:
            raise InputError(f"--time-step {time_step}: the file has no time steps", path)
        return None, {"time_steps": 0}
    k = nsteps - 1 if time_step is None else time_step
    if not -nsteps <= k < nsteps:
        raise InputError(f"--time-step {time_step} is out of range: the file has {nsteps} time steps "
                         f"(0..{nsteps - 1})", path)
    return k % nsteps, {"time_steps": nsteps, "time_step": k % nsteps}


def _nodal(nc, k, n: int) -> dict:
    """The nodal variables at step K, vectors joined: name -> (n,) or (n, 2|3)."""
    if k is None:
        return {}
    names, values = _names(nc, "name_nod_var"), {}
    for i in range(len(names)):
        var = nc.variables.get(f"vals_nod_var{i + 1}")
        if var is not None:
            values[i] = np.asarray(var[k], np.float64)
        elif "vals_nod_var" in nc.variables:  # the older layout: (time, variable, node)
            values[i] = np.asarray(nc.variables["vals_nod_var"][k, i], np.float64)
    return {name: (values[idx[0]] if len(idx) == 1 else np.column_stack([values[i] for i in idx]))
            for name, idx in _vectors(names) if all(i in values for i in idx) and len(values[idx[0]]) == n}


def _elemental(nc, k, kept: list, dropped: list) -> dict:
    """Element variables at step K over the kept blocks, in their order; a variable some kept block lacks
    (the truth table says it is not stored there) is reported and left out."""
    if k is None:
        return {}
    out = {}
    for name, idx in _vectors(_names(nc, "name_elem_var")):
        parts = [[nc.variables.get(f"vals_elem_var{i + 1}eb{b}") for i in idx] for b, _ in kept]
        if any(v is None for p in parts for v in p):
            dropped.append({"part": f"element variable {name}", "cells": 0, "reason": "not stored in every block"})
            continue
        cols = [np.column_stack([np.asarray(v[k], np.float64) for v in p]) for p in parts]
        whole = np.concatenate(cols)
        out[name] = whole[:, 0] if whole.shape[1] == 1 else whole
    return out
