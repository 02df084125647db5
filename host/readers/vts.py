"""VTK XML StructuredGrid (.vts) files: ascii, base64 or raw appended arrays, zlib or lzma compressed,
either byte order."""

from __future__ import annotations

import base64
import binascii
import lzma
import re
import xml.etree.ElementTree as ET
import zlib

import numpy as np

from ..errors import InputError
from .base import MeshData, read_bytes, scalars_from, structured_mesh

EXTENSIONS = (".vts",)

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


class _Decoder:
    """Decodes one DataArray's bytes: VTK's block header [nblocks, blocksize, lastsize, csize...],
    optional compression."""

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
            raise InputError(f"array {name!r}: truncated block header: {count} {self.header.name} values need "
                             f"{count * self.header.itemsize} bytes, {len(data)} present", self.path)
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
            raise InputError(f"array {name!r}: corrupt compression header ({nblocks:,} blocks for {nbytes:,} "
                             f"bytes, {available:,} bytes of data present)", self.path)

    def _payload(self, header: list[int], body: bytes, nbytes: int, name: str) -> bytes:
        if not self.compressor:
            if header[0] != nbytes or len(body) < nbytes:
                raise InputError(f"array {name!r}: header says {header[0]} bytes, expected {nbytes} "
                                 f"({len(body)} present)", self.path)
            return body[:nbytes]
        nblocks, block, last, csizes = header[0], header[1], header[2], header[3:]
        total = 0 if nblocks == 0 else (nblocks - 1) * block + (last if last else block)
        if total != nbytes or block <= 0:
            raise InputError(f"array {name!r}: compressed blocks hold {total:,} bytes ({nblocks:,} of {block:,}, "
                             f"the last {last:,}), expected {nbytes:,}", self.path)
        if sum(csizes) > len(body):
            raise InputError(f"array {name!r}: compressed data truncated ({len(body)} of {sum(csizes)} bytes)",
                             self.path)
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
                raise InputError(f"array {name!r}: block {b} (compressed bytes {pos:,} to {pos + csize:,}) does not "
                                 f"decompress ({self.compressor}: {exc})", self.path) from exc
            if len(chunk) != want:
                raise InputError(f"array {name!r}: block {b} decompresses to {len(chunk)} bytes, expected {want}",
                                 self.path)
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


def read(path: str) -> MeshData:
    """A single-piece StructuredGrid: points and point arrays, split 5 tets per cell like PLOT3D."""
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
        raise InputError(f"bad Extent {extent[:80]!r}: expected 6 integers", path)
    dims = tuple(ext[2 * a + 1] - ext[2 * a] + 1 for a in range(3))
    if min(dims) <= 0:
        raise InputError(f"Extent {extent!r} gives non-positive dims {dims}", path)
    n = dims[0] * dims[1] * dims[2]
    # zlib cannot compress more than ~1032:1, so larger claims cannot be in this file.
    if n * 12 > 1100 * len(raw) + 4096:
        raise InputError(f"Extent {extent!r} ({n:,} points) cannot fit in a {len(raw):,}-byte file", path)
    decoder = _Decoder(root, path)
    if encoding not in (None, "raw", "base64"):
        raise InputError(f"unknown AppendedData encoding {encoding!r}", path)
    offsets = sorted({_int_attr(a, "offset", path) for a in piece.iter("DataArray") if a.get("format") == "appended"})
    if offsets and appended is None:
        raise InputError("arrays refer to appended data but there is no <AppendedData>", path)

    def read_array(el, n=n) -> np.ndarray:   # N tuples: the points' count, or the cells'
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
                    raise InputError(f"array {name!r}: offset {off:,} outside the appended data ({len(appended):,} "
                                     f"bytes)", path)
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
    vectors: dict = {}
    point_data, skipped = scalars_from(arrays, n, vectors=vectors)
    info = {"format": "vts"}
    if skipped:
        info["skipped_point_data"] = skipped
    ncell = int(np.prod([max(d - 1, 0) for d in dims]))
    cell_arrays = {el.get("Name", f"cell_array{k}"): read_array(el, ncell)
                   for k, el in enumerate(piece.findall("./CellData/DataArray"))}
    return structured_mesh(points.astype(np.float64), dims, point_data, path, info, vectors, cell_arrays)
