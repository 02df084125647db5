"""Face matching: the half-faces of a tet mesh paired by their vertex sets (vfray.mesh.prepare's adjacency).

The pairing sorts one 64-bit word per half-face: its smallest vertex id, a hash of its vertex set and its own
index t*4+i, so one in-place np.sort (no argsort) brings the two sides of each interior face together,
vertex by vertex. A hash can collide, so every pair it proposes is checked against the face's exact key
(its sorted vertex ids packed into 63 bits; beyond 2^21 ids their sum, sum of squares and largest), and what
the hash leaves doubtful (groups of other than two, pairs whose ids differ) is matched again exactly.
Memory: 16 bytes per half-face (the word and the key) and the int32 result, whatever the mesh's size."""

from __future__ import annotations

import numpy as np

from .errors import MeshError

# Face i is opposite vertex i; listed counter-clockwise seen from outside for a positive tet.
FACE_VERTS = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])
# Rows per chunk of the column work below: its temporaries stay a few tens of MB at any mesh size.
CHUNK = 1 << 20
EDGES = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))   # a tet's six edges as local vertex pairs
# Odd multipliers of the hash (splitmix64's constants): any odd ones are correct, these spread well.
_MIX = (np.uint64(0x9E3779B97F4A7C15), np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB))


def sorted_triples(tets: np.ndarray, half_faces: np.ndarray) -> np.ndarray:
    """(k, 3) int64 vertex ids (lo, mid, hi) of HALF_FACES t*4+i of TETS."""
    h = np.asarray(half_faces, np.int64)
    ids = np.take_along_axis(np.asarray(tets)[h >> 2], FACE_VERTS[h & 3], axis=1).astype(np.int64)
    ids.sort(axis=1)
    return ids


def _signature(tets: np.ndarray, half_faces: np.ndarray) -> np.ndarray:
    """(3, k) uint64 of HALF_FACES: the sum, the sum of squares and the largest of the face's three vertex ids.
    Two faces with equal signatures have the same vertices (the other two then have the same sum and product),
    and ids below 2^31 keep the squares' sum exact in 64 bits."""
    rows = np.asarray(tets)[half_faces >> 2]
    i = half_faces & 3
    out = np.zeros((3, len(rows)), np.uint64)
    for j in range(4):   # column by column: reductions along a row of four are slow in NumPy
        c = np.where(i == j, 0, rows[:, j]).astype(np.uint64)
        out[0] += c
        out[1] += c * c
        np.maximum(out[2], c, out=out[2])
    return out


def _hash_words(tets: np.ndarray, ibits: int, vbits: int, exact: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """(words, keys), face-major (entry i*m + t is half-face t*4+i). WORDS (4m,) uint64: each half-face's
    smallest vertex id in the top VBITS bits, a hash of its vertex set below, its index t*4+i in the low IBITS;
    sorting them groups the faces of each vertex (neighbours in memory, when the vertices and tets are in a
    space-filling-curve order: vfray.morton) and brings the two sides of a face together. With EXACT (ids
    below 2^21) KEYS holds each half-face's sorted ids (lo, mid, hi) packed into 63 bits, the exact name of
    its vertex set; else None."""
    m = len(tets)
    words = np.empty(4 * m, np.uint64)
    keys = np.empty(4 * m, np.uint64) if exact else None
    low, top = np.uint64(ibits), np.uint64(64 - vbits)
    for r0 in range(0, m, CHUNK):
        r1 = min(r0 + CHUNK, m)
        cols = [np.ascontiguousarray(tets[r0:r1, j]) for j in range(4)]   # contiguous columns: fast passes
        base = np.arange(r0, r1, dtype=np.uint64) << np.uint64(2)
        if not exact:   # the power sums name the set: the first two exactly, the cubes modulo 2^64
            c64 = [c.astype(np.uint64) for c in cols]
            s1, s2, s3 = sum(c64), sum(c * c for c in c64), sum(c * c * c for c in c64)
        for i in range(4):
            a, b, c = (cols[j] for j in FACE_VERTS[i])
            lo = np.minimum(np.minimum(a, b), c).astype(np.uint64)
            if exact:
                hi = np.maximum(np.maximum(a, b), c).astype(np.uint64)
                mid = (a + b + c).astype(np.uint64) - lo - hi   # the sum below 3 * 2^21: no overflow
                x = (lo << np.uint64(42)) | (mid << np.uint64(21)) | hi
                keys[i * m + r0:i * m + r1] = x
                x = x * _MIX[0]
            else:
                o = c64[i]
                x = (s1 - o) * _MIX[0] + (s2 - o * o) * _MIX[1] + (s3 - o * o * o) * _MIX[2]
            x ^= x >> np.uint64(31)
            x *= _MIX[1]
            x ^= x >> np.uint64(29)
            x >>= low + np.uint64(vbits)   # the hash's top bits, between the vertex and the index
            x <<= low
            x |= (lo << top) if vbits else np.uint64(0)
            x |= base + np.uint64(i)
            words[i * m + r0:i * m + r1] = x
    return words, keys


def adjacency(tets: np.ndarray, n_points: int, source: str = "<arrays>", *, tet_names: np.ndarray | None = None,
              point_names: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Pair the half-faces of `tets` with equal vertex sets: (nbr (m,4) int32, number of unique faces).

    nbr[t, i] is the neighbour's half-face u*4+j across face i of tet t, or -1 on the boundary. A triangle used by
    more than two tets, or two tets with the same vertices, is a MeshError naming them as TET_NAMES and
    POINT_NAMES do (the file's numbering of these tets and points; default: their indices here)."""
    tets = np.asarray(tets)
    m = len(tets)
    nh = 4 * m
    if m == 0:
        return np.zeros((0, 4), np.int32), 0
    ibits = max(int(nh - 1).bit_length(), 1)
    vbits = max(int(n_points - 1).bit_length(), 1)
    if 64 - ibits - vbits < 12:   # too few bits left for the hash beside the vertex: the hash alone
        vbits = 0
    exact = n_points <= 1 << 21
    words, keys = _hash_words(tets, ibits, vbits, exact)
    words.sort()
    index_mask = np.uint64((1 << ibits) - 1)
    same = np.empty(nh + 1, bool)   # same[j + 1]: word j and j + 1 share a hash; False at both ends
    same[0] = same[nh] = False
    for j0 in range(0, nh - 1, 4 * CHUNK):   # equal above the index bits: their XOR is below 2^ibits
        j1 = min(j0 + 4 * CHUNK, nh - 1)
        np.less_equal(words[j0 + 1:j1 + 1] ^ words[j0:j1], index_mask, out=same[j0 + 1:j1 + 1])
    words &= index_mask   # the half-face indices, in hash order
    hf = words.view(np.int64)
    # groups of exactly two: a pair start j has same[j + 1] and neither neighbour joins it; the members of
    # larger groups are doubtful. The arrays go as soon as they are read: this is the peak of prepare()
    two = np.flatnonzero(same[1:-1] & ~same[:-2] & ~same[2:])
    big = same[1:] | same[:-1]
    del same
    big[two] = big[two + 1] = False
    doubt = [hf[big]]
    del big
    h0, h1 = np.empty(len(two), np.int32), np.empty(len(two), np.int32)   # half-face ids fit int32 (prepare)
    for c0 in range(0, len(two), CHUNK):
        h0[c0:c0 + CHUNK], h1[c0:c0 + CHUNK] = hf[two[c0:c0 + CHUNK]], hf[two[c0:c0 + CHUNK] + 1]
    del two, hf, words
    equal = np.ones(len(h0), bool)
    for c0 in range(0, len(h0), CHUNK):   # the hash proposes, the vertex ids decide
        a, b = h0[c0:c0 + CHUNK].astype(np.int64), h1[c0:c0 + CHUNK].astype(np.int64)
        if exact:   # keys are face-major: half-face h = t*4+i sits at i*m + t
            equal[c0:c0 + CHUNK] = keys[(a & 3) * m + (a >> 2)] == keys[(b & 3) * m + (b >> 2)]
        else:
            equal[c0:c0 + CHUNK] = (_signature(tets, a) == _signature(tets, b)).all(axis=0)
    del keys
    nbr = np.full(nh, -1, np.int32)
    pairs = int(equal.sum())
    if pairs == len(h0):   # as good as always: no masked copies
        nbr[h0], nbr[h1] = h1, h0
    else:   # pairs whose vertex sets differ are doubtful too
        nbr[h0[equal]], nbr[h1[equal]] = h1[equal], h0[equal]
        doubt += [h0[~equal], h1[~equal]]
    del h0, h1, equal
    doubt = np.concatenate(doubt).astype(np.int64)
    names = (np.arange(m) if tet_names is None else np.asarray(tet_names),
             np.arange(n_points) if point_names is None else np.asarray(point_names))
    if len(doubt):
        pairs += _match_exactly(tets, doubt, nbr, source, names)
    nbr = nbr.reshape(m, 4)
    _check_duplicates(nbr, source, names[0])
    return nbr, nh - pairs


def _match_exactly(tets: np.ndarray, half_faces: np.ndarray, nbr: np.ndarray, source: str, names) -> int:
    """Pair HALF_FACES (those the hash left in doubt) by their vertex ids into NBR; returns the pairs made. An
    error names the first non-manifold face by its vertex ids (lo, mid, hi) as NAMES (tets, points) give them."""
    ids = sorted_triples(tets, half_faces)
    order = np.lexsort((ids[:, 2], ids[:, 1], ids[:, 0]))
    ids, hfs = ids[order], half_faces[order]
    new = np.ones(len(hfs), bool)
    new[1:] = (ids[1:] != ids[:-1]).any(axis=1)
    starts = np.flatnonzero(new)
    sizes = np.diff(np.append(starts, len(hfs)))
    if sizes.size and sizes.max() > 2:
        tet_names, point_names = names
        bad = np.flatnonzero(sizes > 2)
        named = np.sort(point_names[ids[starts[bad]]], axis=1)
        first = bad[np.lexsort((named[:, 2], named[:, 1], named[:, 0]))[0]]
        s0 = starts[first]
        shared = np.sort(tet_names[hfs[s0:s0 + sizes[first]] >> 2])
        verts = tuple(int(v) for v in np.sort(point_names[ids[s0]]))
        raise MeshError(
            f"non-manifold mesh: face {verts} is shared by {len(shared)} tets {[int(t) for t in shared]} "
            f"({len(bad)} such face{'s' if len(bad) > 1 else ''})",
            source,
        )
    p = starts[sizes == 2]
    nbr[hfs[p]] = hfs[p + 1]
    nbr[hfs[p + 1]] = hfs[p]
    return len(p)


def _check_duplicates(nbr: np.ndarray, source: str, tet_names: np.ndarray) -> None:
    """Two faces of a tet span all four of its vertices, so two tets that share two faces are the same cell
    twice: every face of the pair would look interior, and rays would loop between them. The error names the
    pair with the first tet by TET_NAMES."""
    m = len(nbr)
    dup = np.zeros(m, bool)
    for r0 in range(0, m, CHUNK):
        other = nbr[r0:r0 + CHUNK] >> 2   # the neighbour tet; -1 stays -1 on the boundary
        for i, j in EDGES:
            dup[r0:r0 + CHUNK] |= (other[:, i] == other[:, j]) & (other[:, i] >= 0)
    if dup.any():
        which = np.flatnonzero(dup)
        t = int(which[np.argmin(tet_names[which])])
        other = nbr[t] >> 2
        u = int(next(x for x in other if x >= 0 and (other == x).sum() > 1))
        a, b = sorted((int(tet_names[t]), int(tet_names[u])))
        raise MeshError(f"cells {a} and {b} have the same four vertices ({int(dup.sum())} duplicated cells)", source)
