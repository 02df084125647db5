"""What every reader shares: the raw `Mesh`, file checks, point arrays to scalars, and the structured-grid mesh."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .cells import split_structured

__all__ = ["Mesh", "extension", "check_readable", "read_bytes", "scalars_from", "structured_mesh"]


@dataclass
class Mesh:
    """A raw tetrahedral mesh as read: no orientation, validation or adjacency yet (see mesh.prepare)."""

    points: np.ndarray  # (n,3) float64
    tets: np.ndarray  # (m,4) int64, other cell types already split into tets
    point_data: dict = field(default_factory=dict)  # name -> (n,) float64
    source: str = "<arrays>"
    info: dict = field(default_factory=dict)


def extension(path: str) -> str:
    """The lower-case extension that picks the reader; meshio's compressed formats have two dots."""
    name = os.path.basename(path).lower()
    for double in (".vol.gz", ".post.gz", ".dato.gz"):
        if name.endswith(double):
            return double
    return os.path.splitext(name)[1]


def check_readable(path: str) -> None:
    if not os.path.exists(path):
        raise InputError("file not found", path)
    if os.path.isdir(path):
        raise InputError("is a directory, not a mesh file", path)
    if not os.access(path, os.R_OK):
        raise InputError("file is not readable (permission denied)", path)


def read_bytes(path: str) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as exc:
        raise InputError(f"cannot read file: {exc.strerror or exc}", path) from exc


def scalars_from(arrays: dict, n: int, skip_prefixes=()) -> tuple[dict, list]:
    """Point arrays to float64 scalars: 1 component as is, 2 or 3 components as '<name>_magnitude'."""
    out, skipped = {}, []
    for name, arr in arrays.items():
        arr = np.asarray(arr)
        if name.startswith(tuple(skip_prefixes)) or arr.dtype.kind not in "fiub" or arr.shape[:1] != (n,):
            skipped.append(name)
            continue
        if arr.ndim == 1 or (arr.ndim == 2 and arr.shape[1] == 1):
            out[name] = arr.reshape(n).astype(np.float64)
        elif arr.ndim == 2 and arr.shape[1] in (2, 3) and arr.dtype.kind == "f":
            out[f"{name}_magnitude"] = np.sqrt(np.einsum("ij,ij->i", arr, arr, dtype=np.float64))
        else:
            skipped.append(name)
    return out, skipped


def structured_mesh(points, dims, point_data, source, info) -> Mesh:
    """A grid's points (node = i + ni*(j + nj*k)) as a Mesh of 5 tets per cell: PLOT3D and .vts both end here."""
    tets = split_structured(dims)
    ncells = len(tets) // 5
    info.update(dims=tuple(int(d) for d in dims), cells_in={"hexahedron": ncells}, split={"hexahedron": ncells})
    info["split_rule"] = "5 tets per hex, checkerboard parity"
    return Mesh(points, tets, point_data, source, info)
