"""Mesh readers (PLOT3D, VTK XML .vts, SLAC NetCDF, HAVS .off, meshio formats) returning a raw tetrahedral `Mesh`."""

from __future__ import annotations

import base64
import binascii
import lzma
import os
import re
import xml.etree.ElementTree as ET
import zlib

import contextlib
import io
import logging
import warnings

import numpy as np

from ..errors import InputError, MeshError
from .base import Mesh, check_readable, extension, read_bytes, scalars_from, structured_mesh
from . import plot3d
from .cells import split_hexahedra, split_pyramids, split_structured, split_wedges

__all__ = ["Mesh", "load", "split_structured", "split_hexahedra", "split_wedges", "split_pyramids", "FORMATS"]

VTS_EXTENSIONS = (".vts",)
NETCDF_EXTENSIONS = (".ncdf", ".nc")
# Formats read here rather than by meshio; meshio cannot read .vts, the SLAC tables or the HAVS tet .off.
FORMATS = {
    "plot3d": plot3d.EXTENSIONS,
    "vts": VTS_EXTENSIONS,
    "slac-netcdf": NETCDF_EXTENSIONS,
    "havs-off": (".off",),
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
    if mode is not None and ext not in NETCDF_EXTENSIONS:
        raise InputError(f"mode= is for SLAC NetCDF meshes ({'/'.join(NETCDF_EXTENSIONS)}), not '{ext}'", source)
    if ext in VTS_EXTENSIONS:
        return _load_vts(source)
    if ext in NETCDF_EXTENSIONS:
        return _load_slac(source, None if mode is None else os.fspath(mode))
    if ext == ".off" and _is_havs_off(source):
        return _load_havs_off(source)
    return _load_meshio(source, ext)


def _known_other_format(ext: str) -> bool:
    import meshio

    return ext in VTS_EXTENSIONS + NETCDF_EXTENSIONS or ext in meshio.extension_to_filetypes


# ---------------------------------------------------------------------------------------------
# VTK XML StructuredGrid (.vts)

_VTK_TYPES = {
    "Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2", "Int32": "i4", "UInt32": "u4",
    "Int64": "i8", "UInt64": "u8", "Float32": "f4", "Float64": "f8",
}  # fmt: skip


def _b64chars(nbytes: int) -> int:
    return -(-nbytes // 3) * 4


def _b64(text: bytes, path: str, name: str) -> bytes:
    try:
        return base64.b64decode(text, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise InputError(f"array {name!r}: bad base64 data ({exc})", path) from exc


class _VtsDecoder:
    """Decodes one DataArray's bytes: VTK's block header [nblocks, blocksize, lastsize, csize...], optional compression."""

    def __init__(self, root, path: str):
        self.path = path
        order = root.get("byte_order", "LittleEndian")
        if order not in ("LittleEndian", "BigEndian"):
            raise InputError(f"unknown byte_order {order!r}", path)
        self.order = "<" if order == "LittleEndian" else ">"
        htype = root.get("header_type", "UInt32")
        if htype not in ("UInt32", "UInt64"):
            raise InputError(f"unknown header_type {htype!r}", path)
        self.header = np.dtype(self.order + _VTK_TYPES[htype])
        comp = root.get("compressor", "")
        known = {"": None, "vtkZLibDataCompressor": "zlib", "vtkLZMADataCompressor": "lzma"}
        if comp not in known:
            raise InputError(f"unsupported compressor {comp!r} (zlib, lzma or none)", path)
        self.compressor = known[comp]

    def _ints(self, data: bytes, count: int, name: str) -> list[int]:
        if len(data) < count * self.header.itemsize:
            raise InputError(f"array {name!r}: truncated header", self.path)
        return [int(x) for x in np.frombuffer(data, self.header, count)]

    def from_base64(self, text: bytes, nbytes: int, name: str) -> bytes:
        """Header and data may be encoded together (meshio) or separately (VTK): handle both."""
        text = b"".join(text.split())
        hs = self.header.itemsize
        nhead = 1
        if self.compressor:
            nhead = 3 + self._ints(_b64(text[: _b64chars(hs)], self.path, name), 1, name)[0]
            self._check_blocks(nhead - 3, nbytes, len(text), name)
        hb = nhead * hs
        hchars = _b64chars(hb)
        head = _b64(text[:hchars], self.path, name)
        header = self._ints(head, nhead, name)
        if hb % 3 == 0 or text[hchars - 1 : hchars] == b"=":
            body = _b64(text[hchars:], self.path, name)
        else:
            body = _b64(text, self.path, name)[hb:]
        return self._payload(header, body, nbytes, name)

    def from_raw(self, data: bytes, nbytes: int, name: str) -> bytes:
        hs = self.header.itemsize
        nhead = 1
        if self.compressor:
            nhead = 3 + self._ints(data, 1, name)[0]
            self._check_blocks(nhead - 3, nbytes, len(data), name)
        header = self._ints(data, nhead, name)
        return self._payload(header, data[nhead * hs :], nbytes, name)

    def _check_blocks(self, nblocks: int, nbytes: int, available: int, name: str) -> None:
        # Sizes first, so a corrupt header can neither allocate nor loop without bound.
        if nblocks < 0 or nblocks * self.header.itemsize > available or (nblocks == 0) != (nbytes == 0):
            raise InputError(f"array {name!r}: corrupt compression header ({nblocks} blocks)", self.path)

    def _payload(self, header: list[int], body: bytes, nbytes: int, name: str) -> bytes:
        if not self.compressor:
            if header[0] != nbytes or len(body) < nbytes:
                raise InputError(f"array {name!r}: header says {header[0]} bytes, expected {nbytes} ({len(body)} present)", self.path)
            return body[:nbytes]
        nblocks, block, last, csizes = header[0], header[1], header[2], header[3:]
        total = 0 if nblocks == 0 else (nblocks - 1) * block + (last if last else block)
        if total != nbytes or block <= 0:
            raise InputError(f"array {name!r}: compressed blocks hold {total} bytes, expected {nbytes}", self.path)
        if sum(csizes) > len(body):
            raise InputError(f"array {name!r}: compressed data truncated ({len(body)} of {sum(csizes)} bytes)", self.path)
        out, pos = [], 0
        for b, csize in enumerate(csizes):
            want = block if (b < nblocks - 1 or not last) else last
            try:
                if self.compressor == "zlib":
                    d = zlib.decompressobj()
                else:
                    d = lzma.LZMADecompressor()
                chunk = d.decompress(body[pos : pos + csize], want + 1)  # bounded: no zip bombs
            except (zlib.error, lzma.LZMAError, ValueError, EOFError) as exc:
                raise InputError(f"array {name!r}: block {b} does not decompress ({exc})", self.path) from exc
            if len(chunk) != want:
                raise InputError(f"array {name!r}: block {b} decompresses to {len(chunk)} bytes, expected {want}", self.path)
            out.append(chunk)
            pos += csize
        return b"".join(out)


def _split_appended(raw: bytes, path: str):
    """Split off <AppendedData>, whose raw bytes are not XML: (xml text, encoding, appended bytes)."""
    start = raw.find(b"<AppendedData")
    if start < 0:
        return raw, None, None
    m = re.compile(rb"<AppendedData\b([^>]*)>").match(raw, start)
    if not m:
        raise InputError("malformed <AppendedData> tag", path)
    enc = re.search(rb'encoding\s*=\s*"([^"]*)"', m.group(1))
    encoding = enc.group(1).decode("ascii", "replace") if enc else "raw"
    underscore = raw.find(b"_", m.end())
    end = raw.rfind(b"</AppendedData>")
    if underscore < 0 or end < underscore:
        raise InputError("appended data is truncated (no '_' marker or no </AppendedData>)", path)
    return raw[:start] + b"</VTKFile>", encoding, raw[underscore + 1 : end]


def _int_attr(el, name: str, path: str, default=None) -> int:
    value = el.get(name)
    if value is None:
        if default is None:
            raise InputError(f"<{el.tag}> has no {name}", path)
        return default
    try:
        return int(value)
    except ValueError as exc:
        raise InputError(f"<{el.tag}> {name}={value!r} is not an integer", path) from exc


def _load_vts(path: str) -> Mesh:
    raw = read_bytes(path)
    text, encoding, appended = _split_appended(raw, path)
    try:
        root = ET.fromstring(text)
    except (ET.ParseError, ValueError, LookupError) as exc:  # LookupError: a bogus encoding= declaration
        raise InputError(f"not a VTK XML file ({exc})", path) from exc
    if root.tag != "VTKFile" or root.get("type") != "StructuredGrid":
        raise InputError(f"not a VTK StructuredGrid file (root <{root.tag}> type={root.get('type')!r})", path)
    pieces = root.findall("./StructuredGrid/Piece")
    if len(pieces) != 1:
        raise InputError(f".vts files with {len(pieces)} pieces are not supported (exactly one)", path)
    piece = pieces[0]
    extent = piece.get("Extent") or root.find("StructuredGrid").get("WholeExtent") or ""
    try:
        ext = [int(v) for v in extent.split()]
    except ValueError:
        ext = []
    if len(ext) != 6:
        raise InputError(f"bad Extent {extent!r}", path)
    dims = tuple(ext[2 * a + 1] - ext[2 * a] + 1 for a in range(3))
    if min(dims) <= 0:
        raise InputError(f"Extent {extent!r} gives non-positive dims {dims}", path)
    n = dims[0] * dims[1] * dims[2]
    # zlib cannot compress more than ~1032:1, so larger claims cannot be in this file.
    if n * 12 > 1100 * len(raw) + 4096:
        raise InputError(f"Extent {extent!r} ({n:,} points) cannot fit in a {len(raw):,}-byte file", path)
    decoder = _VtsDecoder(root, path)
    if encoding not in (None, "raw", "base64"):
        raise InputError(f"unknown AppendedData encoding {encoding!r}", path)
    offsets = sorted({_int_attr(a, "offset", path) for a in piece.iter("DataArray") if a.get("format") == "appended"})
    if offsets and appended is None:
        raise InputError("arrays refer to appended data but there is no <AppendedData>", path)

    def read_array(el) -> np.ndarray:
        name = el.get("Name", "Points")
        vtype = el.get("type")
        if vtype not in _VTK_TYPES:
            raise InputError(f"array {name!r}: unsupported type {vtype!r}", path)
        ncomp = _int_attr(el, "NumberOfComponents", path, 1)
        if not 1 <= ncomp <= 64:
            raise InputError(f"array {name!r}: NumberOfComponents={ncomp}", path)
        dtype = np.dtype(decoder.order + _VTK_TYPES[vtype])
        count = n * ncomp
        fmt = el.get("format", "ascii")
        if fmt == "ascii":
            tokens = (el.text or "").split()
            if len(tokens) != count:
                raise InputError(f"array {name!r}: {len(tokens)} ascii values, expected {count}", path)
            try:
                values = np.array(tokens, dtype=np.float64 if dtype.kind == "f" else np.int64)
            except (ValueError, OverflowError) as exc:
                raise InputError(f"array {name!r}: bad ascii value ({exc})", path) from exc
        else:
            if fmt == "binary":
                data = decoder.from_base64((el.text or "").encode("ascii", "replace"), count * dtype.itemsize, name)
            elif fmt == "appended":
                off = _int_attr(el, "offset", path)
                if not 0 <= off < len(appended):
                    raise InputError(f"array {name!r}: offset {off} outside the appended data", path)
                if encoding == "base64":
                    nxt = next((o for o in offsets if o > off), len(appended))
                    data = decoder.from_base64(appended[off:nxt], count * dtype.itemsize, name)
                else:
                    data = decoder.from_raw(appended[off:], count * dtype.itemsize, name)
            else:
                raise InputError(f"array {name!r}: unknown format {fmt!r}", path)
            values = np.frombuffer(data, dtype, count)
        return values.reshape(n, ncomp) if ncomp > 1 else values.reshape(n)

    points_el = piece.find("./Points/DataArray")
    if points_el is None:
        raise InputError("no <Points> array", path)
    points = read_array(points_el)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"Points have {points.shape[1] if points.ndim == 2 else 1} components, expected 3", path)
    arrays = {}
    for el in piece.findall("./PointData/DataArray"):
        arrays[el.get("Name", f"array{len(arrays)}")] = read_array(el)
    point_data, skipped = scalars_from(arrays, n)
    info = {"format": "vts"}
    if skipped:
        info["skipped_point_data"] = skipped
    cell_arrays = [el.get("Name") for el in piece.findall("./CellData/DataArray")]
    if cell_arrays:
        info["ignored_cell_data"] = cell_arrays
    return structured_mesh(points.astype(np.float64), dims, point_data, path, info)


# ---------------------------------------------------------------------------------------------
# SLAC Omega3P NetCDF-3 (README "slac_pillbox")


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
        msg = str(exc).splitlines()[0][:200] if str(exc) else ""
        raise InputError(f"corrupt NetCDF {what}: {type(exc).__name__}: {msg}", path) from exc


def _load_slac(path: str, mode: str | None) -> Mesh:
    var = _read_netcdf(path, "mesh")
    coords = var.get("coords")
    if coords is None or coords.ndim != 2 or coords.shape[1] != 3 or coords.dtype.kind not in "fi":
        raise InputError("no coords(ncoords, 3) variable: not a SLAC mesh file", path)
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
    point_data = {}
    if mode is not None:
        check_readable(mode)
        mvar = _read_netcdf(mode, "mode file")
        fields = {k: v for k, v in mvar.items() if k != "coords" and v.ndim >= 1}
        sized = {k for k, v in fields.items() if v.shape[0] == n}
        if not sized:
            have = mvar["coords"].shape[0] if "coords" in mvar and mvar["coords"].ndim else "no"
            raise InputError(f"mode file has no per-vertex field for the mesh's {n} vertices (it has {have} coords)", mode)
        # |E| first: it is the natural scalar to render (README), so it is the default.
        ordered = dict(sorted(((k, fields[k]) for k in sized), key=lambda kv: kv[0] != "efield"))
        point_data, skipped = scalars_from(ordered, n)
        info["mode_source"] = mode
        for k in ("frequency", "qualityfactor"):
            if k in mvar and mvar[k].ndim == 0:
                info[k] = float(mvar[k])
    return Mesh(coords.astype(np.float64), tets, point_data, path, info)


# ---------------------------------------------------------------------------------------------
# HAVS / VF-Ray .off: "numVerts numTets", then x y z s lines, then v0 v1 v2 v3 lines (README)


def _is_havs_off(path: str) -> bool:
    with open(path, "rb") as f:
        first = f.read(256).lstrip()
    return not first.upper().startswith(b"OFF") and re.match(rb"\d+\s+\d+\s*[\r\n]", first) is not None


def _load_havs_off(path: str) -> Mesh:
    tokens = read_bytes(path).decode("ascii", "replace").split()
    try:
        nv, nt = int(tokens[0]), int(tokens[1])
    except (IndexError, ValueError) as exc:
        raise InputError("HAVS .off header must be 'numVerts numTets'", path) from exc
    if len(tokens) < 2 + 4 * nv + 4 * nt:
        raise InputError(f"HAVS .off file is truncated: {nv} verts and {nt} tets need {2 + 4 * nv + 4 * nt} values, found {len(tokens)}", path)
    try:
        verts = np.array(tokens[2 : 2 + 4 * nv], dtype=np.float64).reshape(nv, 4)
        tets = np.array(tokens[2 + 4 * nv : 2 + 4 * nv + 4 * nt], dtype=np.int64).reshape(nt, 4)
    except ValueError as exc:
        raise InputError(f"HAVS .off file has a bad number ({exc})", path) from exc
    info = {"format": "havs-off", "cells_in": {"tetra": nt}, "split": {}}
    return Mesh(np.ascontiguousarray(verts[:, :3]), tets, {"scalar": verts[:, 3].copy()}, path, info)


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
