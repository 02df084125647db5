"""HAVS / VF-Ray tetrahedral .off files: "numVerts numTets", then x y z s lines, then v0 v1 v2 v3 lines (README)."""

from __future__ import annotations

import re

import numpy as np

from ..errors import InputError
from .base import MeshData, read_bytes

EXTENSIONS = (".off",)


def is_havs(path: str) -> bool:
    """A count line 'numVerts numTets' first, not the 'OFF' keyword of the Geomview surface files meshio reads."""
    with open(path, "rb") as f:
        first = f.read(256).lstrip()
    return not first.upper().startswith(b"OFF") and re.match(rb"\d+\s+\d+\s*[\r\n]", first) is not None


def read(path: str) -> MeshData:
    """The tets and the one per-vertex scalar (named 'scalar') of a HAVS .off file."""
    tokens = read_bytes(path).decode("ascii", "replace").split()
    try:
        nv, nt = int(tokens[0]), int(tokens[1])
    except (IndexError, ValueError) as exc:
        raise InputError("HAVS .off header must be 'numVerts numTets'", path) from exc
    if len(tokens) < 2 + 4 * nv + 4 * nt:
        raise InputError(f"HAVS .off file is truncated: {nv} verts and {nt} tets need {2 + 4 * nv + 4 * nt} values, "
                         f"found {len(tokens)}", path)
    verts = _table(tokens, 2, nv, np.float64, "vertex (x y z s)", path)
    tets = _table(tokens, 2 + 4 * nv, nt, np.int64, "tet (v0 v1 v2 v3)", path)
    info = {"format": "havs-off", "cells_in": {"tetra": nt}, "split": {}}
    return MeshData(np.ascontiguousarray(verts[:, :3]), tets, {"scalar": verts[:, 3].copy()}, path, info)


def _table(tokens: list, start: int, rows: int, dtype, what: str, path: str) -> np.ndarray:
    """ROWS x 4 numbers from token START on; a bad one is named by its row and value."""
    words = tokens[start : start + 4 * rows]
    try:
        return np.array(words, dtype=dtype).reshape(rows, 4)
    except (ValueError, OverflowError):
        bad = next((i for i, w in enumerate(words) if not _parses(w, dtype)), 0)
        raise InputError(f"HAVS .off {what} table: row {bad // 4} has a bad number {words[bad][:40]!r} "
                         f"(value {start + bad + 1} of the file)", path) from None


def _parses(word: str, dtype) -> bool:
    try:
        np.array([word], dtype=dtype)
    except (ValueError, OverflowError):
        return False
    return True
