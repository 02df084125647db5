"""HAVS / VF-Ray tetrahedral .off files: "numVerts numTets", then x y z s lines, then v0 v1 v2 v3 lines (README)."""

from __future__ import annotations

import re

import numpy as np

from ..errors import InputError
from .base import Mesh, read_bytes

EXTENSIONS = (".off",)


def is_havs(path: str) -> bool:
    """A count line 'numVerts numTets' first, not the 'OFF' keyword of the Geomview surface files meshio reads."""
    with open(path, "rb") as f:
        first = f.read(256).lstrip()
    return not first.upper().startswith(b"OFF") and re.match(rb"\d+\s+\d+\s*[\r\n]", first) is not None


def read(path: str) -> Mesh:
    """The tets and the one per-vertex scalar (named 'scalar') of a HAVS .off file."""
    tokens = read_bytes(path).decode("ascii", "replace").split()
    try:
        nv, nt = int(tokens[0]), int(tokens[1])
    except (IndexError, ValueError) as exc:
        raise InputError("HAVS .off header must be 'numVerts numTets'", path) from exc
    if len(tokens) < 2 + 4 * nv + 4 * nt:
        raise InputError(f"HAVS .off file is truncated: {nv} verts and {nt} tets need {2 + 4 * nv + 4 * nt} values, "
                         f"found {len(tokens)}", path)
    try:
        verts = np.array(tokens[2 : 2 + 4 * nv], dtype=np.float64).reshape(nv, 4)
        tets = np.array(tokens[2 + 4 * nv : 2 + 4 * nv + 4 * nt], dtype=np.int64).reshape(nt, 4)
    except ValueError as exc:
        raise InputError(f"HAVS .off file has a bad number ({exc})", path) from exc
    info = {"format": "havs-off", "cells_in": {"tetra": nt}, "split": {}}
    return Mesh(np.ascontiguousarray(verts[:, :3]), tets, {"scalar": verts[:, 3].copy()}, path, info)
