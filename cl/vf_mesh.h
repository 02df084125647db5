/* The tetrahedral mesh as the device holds it: the preprocessing's list of vertices and list
 * of cells (seed §4), packed so that a cell is just what FindNextFace needs (vfray.layout):
 * the XOR of its four vertex ids and its neighbour across each face.  A ray enters a cell
 * through a face whose three ids it holds, so the fourth is D = XOR ^ A ^ B ^ C, and the
 * neighbour across a face is in the slot given by the rank of the opposite vertex's id
 * among the four (slot i: opposite the i-th smallest id).  Rays start on the external faces
 * (the seed's list of external faces): those alone keep their vertex ids, (A, B, C, tet) in
 * outward order, and a visible face is an index into that table.
 *
 * Build parameters (set by vfray.layout for the mesh): VF_TET_WORDS 32-bit words per tet,
 * VF_TET_VBITS bits of the XOR, VF_TET_NBITS bits of each of the four neighbour ids (all
 * ones: no neighbour).  Fields may straddle a word; the buffer has one spare word at the end.
 * VF_CELL_DATA (cell-centred data, what finite-volume codes write): the scalar is one value per tet,
 * cell_s[T], constant over the cell; the points' w is then unused. */
#ifndef VF_MESH_H
#define VF_MESH_H
#pragma OPENCL FP_CONTRACT OFF
#include "vf_inline.h"
#include "vf_real.h"

#ifndef VF_TET_WORDS
#error "VF_TET_WORDS, VF_TET_VBITS, VF_TET_NBITS come from vfray.layout (the renderer defines them)"
#endif


#define VF_TET_NONE ((uint)((1ul << VF_TET_NBITS) - 1ul))

typedef struct {
    __global const real4 *points;  /* x, y, z, scalar: world, or the frame's projection (orthographic) */
    __global const uint *tets;      /* packed: XOR of the vertex ids, four neighbour ids */
    __global const int4 *bface;     /* external faces: (A, B, C) outward, the tet */
    int max_steps;                  /* bound on a ray's cell steps (VF_STAT_BOUND) */
#ifdef VF_CELL_DATA
    __global const real *cell_s;    /* the scalar of each tet (cell data) */
#endif
} vf_mesh;

/* the WIDTH-bit field at bit OFFSET of tet T's words (WIDTH <= 32) */
VF_INLINE uint tet_field(__global const uint *w, int T, int offset, int width)
{
    __global const uint *p = w + ((size_t)T * VF_TET_WORDS + (offset >> 5));
    const ulong both = (ulong)p[0] | ((ulong)p[1] << 32);
    return (uint)((both >> (offset & 31)) & ((1ul << width) - 1ul));
}

/* XOR of tet T's four vertex ids */
VF_INLINE int tet_xor(const vf_mesh *m, int T) { return (int)tet_field(m->tets, T, 0, VF_TET_VBITS); }

/* the tet across slot SLOT of tet T, -1 on the boundary */
VF_INLINE int tet_neighbour(const vf_mesh *m, int T, int slot)
{
    const uint v = tet_field(m->tets, T, VF_TET_VBITS + slot * VF_TET_NBITS, VF_TET_NBITS);
    return v == VF_TET_NONE ? -1 : (int)v;
}

/* the slot of the face opposite vertex a in the tet {a, b, c, d}: a's rank among the four ids */
VF_INLINE int tet_slot(int a, int b, int c, int d) { return (b < a) + (c < a) + (d < a); }

/* world (or projected) vertices of external face b in outward order */
VF_INLINE void mesh_face_points(const vf_mesh *m, int b, real4 *A, real4 *B, real4 *C)
{
    const int4 f = m->bface[b];
    *A = m->points[f.x];
    *B = m->points[f.y];
    *C = m->points[f.z];
}

#endif
