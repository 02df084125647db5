"""SLAC Omega3P NetCDF-3 meshes (coords + tetrahedron tables)
and their mode files of per-vertex fields (README "slac_pillbox")."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .base import MeshData, check_readable, read_bytes, reason, scalars_from

EXTENSIONS = (".ncdf", ".nc")


def _read_netcdf(path: str, what: str) -> dict:
    """All variables of a NetCDF-3 file, copied out (mmap=False: no handle outlives the call)."""
    import scipy.io

    head = read_bytes(path)[:4]
    if head[:3] == b"\x89HD" or head == b"\x89HDF":
        raise InputError(f"{what} is NetCDF-4/HDF5; only NetCDF-3 (classic or 64-bit offset) is supported", path)
    if head not in (b"CDF\x01", b"CDF\x02"):
        raise InputError(f"{what} is not a NetCDF-3 file (bad magic {head!r})", path)
    try:
        with scipy.io.netcdf_file(path, "r", mmap=False) as f:
            return {name: np.array(var.data, copy=True) for name, var in f.variables.items()}
    except Exception as exc:  # scipy raises many types (struct, ValueError, TypeError...) on corrupt headers
        raise InputError(f"corrupt NetCDF {what}: scipy's NetCDF reader refuses it ({reason(exc)})", path) from exc


def read(path: str, mode: str | None) -> MeshData:
    """The interior and exterior tet tables of a mesh file, plus the per-vertex fields of a mode file when given."""
    var = _read_netcdf(path, "mesh")
    coords = var.get("coords")
    if coords is None:
        raise InputError(f"no coords(ncoords, 3) variable (it has {', '.join(var) or 'none'}): not a SLAC mesh "
                         f"file", path)
    if coords.ndim != 2 or coords.shape[1] != 3 or coords.dtype.kind not in "fi":
        raise InputError(f"coords has shape {coords.shape} ({coords.dtype}), expected (ncoords, 3) numbers: not a "
                         f"SLAC mesh file", path)
    tables = {k: v for k, v in var.items() if k in ("tetrahedron_interior", "tetrahedron_exterior")}
    if not tables:
        raise InputError("no tetrahedron_interior or tetrahedron_exterior table: not a SLAC mesh file", path)
    parts = []
    for name, table in tables.items():
        if table.ndim != 2 or table.shape[1] < 5 or table.dtype.kind not in "iu":
            raise InputError(f"{name} has shape {table.shape} ({table.dtype}), expected (k, >=5) integers", path)
        parts.append(table[:, 1:5].astype(np.int64))  # columns: region id, n0..n3, [face flags]
    tets = np.concatenate(parts)
    regions = np.concatenate([t[:, 0] for t in tables.values()])
    ids, counts = np.unique(regions, return_counts=True)
    info = {
        "format": "slac-netcdf",
        "cells_in": {k: len(v) for k, v in tables.items()},
        "regions": {int(i): int(c) for i, c in zip(ids, counts)},
        "split": {},
    }
    n = len(coords)
    point_data, vectors = {}, {}
    if mode is not None:
        check_readable(mode)
        mvar = _read_netcdf(mode, "mode file")
        fields = {k: v for k, v in mvar.items() if k != "coords" and v.ndim >= 1}
        sized = {k for k, v in fields.items() if v.shape[0] == n}
        if not sized:
            have = mvar["coords"].shape[0] if "coords" in mvar and mvar["coords"].ndim else "no"
            raise InputError(f"mode file has no per-vertex field for the mesh's {n} vertices (it has {have} coords)",
                             mode)
        # |E| first: it is the natural scalar to render (README), so it is the default.
        ordered = dict(sorted(((k, fields[k]) for k in sized), key=lambda kv: kv[0] != "efield"))
        point_data, skipped = scalars_from(ordered, n, vectors=vectors)
        info["mode_source"] = mode
        for k in ("frequency", "qualityfactor"):
            if k in mvar and mvar[k].ndim == 0 and mvar[k].dtype.kind in "fiu":  # a char variable is no number
                info[k] = float(mvar[k])
    return MeshData(coords.astype(np.float64), tets, point_data, path, info, vectors=vectors)
