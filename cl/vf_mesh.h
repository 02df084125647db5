/* The tetrahedral mesh as the device holds it: the preprocessing's list of vertices and list
 * of cells (seed §4), plus each cell's neighbour across each face, the step FindNextFace
 * takes.  A face of a cell is a half-face hf = tet*4 + face; an external face (the seed's
 * list of external faces, the `boundary` buffer) is a half-face without a neighbour. */
#ifndef VF_MESH_H
#define VF_MESH_H
#pragma OPENCL FP_CONTRACT OFF

/* Face i of a tet is opposite vertex i; outward vertex order for a positive tet
 * (mirrors vfray.mesh.FACE_VERTS). */
__constant int VF_FACE[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};

typedef struct {
    __global const float4 *points;  /* x, y, z, scalar */
    __global const int4 *tets;
    __global const int *nbr;        /* 4 per tet: neighbour*4 + its face, or -1 */
    int max_steps;                  /* bound on a ray's cell steps (VF_STAT_BOUND) */
} vf_mesh;

/* vertex i (0..3) of a tet's vertex ids */
inline int mesh_vertex(int4 t, int i) { return i == 0 ? t.x : i == 1 ? t.y : i == 2 ? t.z : t.w; }

/* world vertices (x, y, z, scalar) of half-face hf in outward order */
inline void mesh_face_points(const vf_mesh *m, int hf, float4 *A, float4 *B, float4 *C)
{
    const int4 tv = m->tets[hf >> 2];
    const int g = hf & 3;
    *A = m->points[mesh_vertex(tv, VF_FACE[g][0])];
    *B = m->points[mesh_vertex(tv, VF_FACE[g][1])];
    *C = m->points[mesh_vertex(tv, VF_FACE[g][2])];
}

#endif
