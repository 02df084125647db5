"""The compact device layout of a tetrahedral mesh: bit-packed tets and the boundary-face table (cl/vf_mesh.h).

The traversal (seed Algorithm 1) never needs a tet's four vertex ids: it enters a tet
through a face whose three ids it already holds, so one more number finds the fourth,
the XOR of the four ids (D = x ^ A ^ B ^ C).  And it needs the neighbour across the exit
face, named by the vertex opposite it: slot i holds the neighbour opposite the i-th
smallest vertex id, so the slot is the opposite vertex's rank among the four (three
compares).  Per tet that is the XOR and four neighbour ids, packed into 3, 4 or 5 32-bit
words (12 B/tet up to 2^17 vertices and 2^19 - 1 tets, 16 B up to 2^24 and 2^26 - 1, 20 B
beyond), against 32 B for vertex ids plus neighbour half-faces.
Only boundary faces, where rays enter, keep their vertex ids: (A, B, C, tet) in outward
order."""

from __future__ import annotations

import dataclasses

import numpy as np

from .faces import CHUNK, FACE_VERTS


@dataclasses.dataclass(frozen=True)
class PackedTets:
    """The packed tets and the compile-time parameters the kernels read them with."""

    words: np.ndarray   # (ntets * words_per_tet + 1,) uint32; one trailing word so a field read never leaves the buffer
                        # (None once uploaded: Pipeline.layout keeps the parameters, the device the words)
    words_per_tet: int
    vbits: int          # bits of the XOR field (enough for the largest vertex id)
    nbits: int          # bits of each neighbour field; all ones: no neighbour (a boundary face)

    def defines(self) -> dict:
        return {"VF_TET_WORDS": self.words_per_tet, "VF_TET_VBITS": self.vbits, "VF_TET_NBITS": self.nbits}


# The three layouts: (32-bit words per tet, XOR bits, neighbour bits).  Fixed, not fitted to each
# mesh, so that a program is built for at most three layouts, not once per mesh size.  Meshes
# have about 5-6 tets per vertex, so neighbour fields get ~2 bits more than the XOR.
LAYOUTS = ((3, 17, 19), (4, 24, 26), (5, 32, 32))


def choose_widths(n_points: int, n_tets: int) -> tuple[int, int, int]:
    """(words per tet, XOR bits, neighbour bits): the narrowest layout that holds N_POINTS vertex ids and
    N_TETS tet ids plus the boundary sentinel (all ones)."""
    for words, vbits, nbits in LAYOUTS:
        if n_points <= 1 << vbits and n_tets <= (1 << nbits) - 1:
            return words, vbits, nbits
    raise ValueError(f"{n_points} points / {n_tets} tets exceed 32-bit ids")


def pack_tets(tets: np.ndarray, nbr: np.ndarray, n_points: int, words_per_tet: int | None = None) -> PackedTets:
    """Pack TETS (m, 4) vertex ids and NBR (m, 4) neighbour half-faces (tet*4 + face opposite vertex i, or -1).

    WORDS_PER_TET forces a wider layout (tests check that every layout gives the same image)."""
    tets = np.asarray(tets)
    m = len(tets)
    words, vbits, nbits = choose_widths(n_points, m)
    if words_per_tet is not None:
        wide = {w: (w, v, nb) for w, v, nb in LAYOUTS}
        if words_per_tet not in wide or words_per_tet < words:
            raise ValueError(f"{words_per_tet} words per tet cannot hold this mesh (needs {words})")
        words, vbits, nbits = wide[words_per_tet]
    flat = np.zeros(m * words + 1, np.uint32)
    rows = flat[: m * words].reshape(m, words)
    for r0 in range(0, m, CHUNK):   # a chunk of tets at a time: the 64-bit temporaries stay small
        rows[r0:r0 + CHUNK] = _pack_rows(tets[r0:r0 + CHUNK], np.asarray(nbr[r0:r0 + CHUNK]), words, vbits, nbits)
    return PackedTets(flat, words, vbits, nbits)


def _pack_rows(tets: np.ndarray, nbr: np.ndarray, words: int, vbits: int, nbits: int) -> np.ndarray:
    """(k, words) uint32: the packed rows of K tets (pack_tets), column by column."""
    k = len(tets)
    ids = [np.ascontiguousarray(tets[:, i]) for i in range(4)]
    other = [np.ascontiguousarray(nbr[:, i]) >> 2 for i in range(4)]   # the neighbour tet; -1 stays -1
    # slot s: the face opposite the s-th smallest id; a vertex's rank is how many of the others come before
    # it (smaller, or equal and earlier: a stable sort's order)
    rank = [sum(((ids[j] <= ids[i]) if j < i else (ids[j] < ids[i])).astype(np.int8) for j in range(4) if j != i)
            for i in range(4)]
    sentinel = np.int64((1 << nbits) - 1)
    fields = [(ids[0] ^ ids[1] ^ ids[2] ^ ids[3], vbits)]
    for slot in range(4):
        v = np.full(k, -1, np.int64)
        for i in range(4):
            np.copyto(v, other[i], where=rank[i] == slot)
        fields.append((np.where(v < 0, sentinel, v), nbits))
    out = np.zeros((words + 1, k), np.uint64)          # one spare word for the carry; a row per word
    offset = 0
    for value, width in fields:  # five fields, each a column operation
        w, sh = divmod(offset, 32)
        v = value.astype(np.uint64)
        out[w] |= (v << np.uint64(sh)) & np.uint64(0xFFFFFFFF)
        if sh + width > 32:
            out[w + 1] |= v >> np.uint64(32 - sh)
        offset += width
    return out[:words].T.astype(np.uint32)


def unpack_tets(p: PackedTets, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(xor (m,), neighbour tets (m, 4) by sorted-vertex slot, -1 on the boundary): the inverse, for tests."""
    w = np.zeros((m, p.words_per_tet + 1), np.uint64)
    w[:, : p.words_per_tet] = p.words[: m * p.words_per_tet].reshape(m, p.words_per_tet)
    out = []
    offset = 0
    for width in (p.vbits, p.nbits, p.nbits, p.nbits, p.nbits):
        k, sh = divmod(offset, 32)
        both = w[:, k] | (w[:, k + 1] << np.uint64(32))
        out.append((both >> np.uint64(sh)) & np.uint64((1 << width) - 1))
        offset += width
    xor = out[0].astype(np.int64)
    slots = np.stack(out[1:], axis=1).astype(np.int64)
    slots[slots == (1 << p.nbits) - 1] = -1
    return xor, slots


def boundary_table(tets: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    """(k, 4) int32 rows (A, B, C, tet) of the boundary half-faces, vertices in outward order (cl/vf_mesh.h)."""
    hf = np.asarray(boundary, dtype=np.int64)
    t = hf >> 2
    ids = np.take_along_axis(np.asarray(tets)[t], FACE_VERTS[hf & 3], axis=1)
    return np.ascontiguousarray(np.column_stack([ids, t]), dtype=np.int32)


def device_mesh_bytes(n_points: int, n_tets: int, n_boundary: int, real_bytes: int = 4,
                      cell_data: bool = False) -> dict:
    """The device memory a prepared mesh takes (what vfray.pipeline.Pipeline uploads): the points (x, y, z, s
    in the kernels' reals), the packed tets (choose_widths, one trailing word), the external faces and, for
    cell data, one real per tet."""
    words = choose_widths(n_points, n_tets)[0]
    out = {"points": 4 * real_bytes * n_points, "tets": 4 * (words * n_tets + 1),
           "boundary_faces": 16 * max(n_boundary, 1)}
    if cell_data:
        out["cell_data"] = real_bytes * n_tets
    out["total"] = sum(out.values())
    return out
