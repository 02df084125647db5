/* Argument lists and fragment output shared by the entry kernels.
 *
 * Non-convex meshes: a pixel's ray may leave and re-enter the mesh, so each (visible
 * face, pixel) pair yields one fragment (colour, alpha, entry depth) in a per-pixel slot
 * range counted by scan_count; vf_composite sorts a pixel's fragments by depth and
 * composites front to back.  No scheduler ever writes a pixel directly: no races. */
#ifndef VF_FRAME_H
#define VF_FRAME_H
#pragma OPENCL FP_CONTRACT OFF

#include "vf_stats.h"
#include "vf_tet.h"

#ifdef VF_CELL_DATA   /* the per-tet scalar after the others (vfray.frame.DeviceMesh.args) */
#define VF_MESH_ARGS __global const real4 *points, __global const uint *tets, __global const int4 *bface, int max_steps, \
    __global const real *cell_s
#define VF_MESH_CELL_SETUP m.cell_s = cell_s;
#else
#define VF_MESH_ARGS __global const real4 *points, __global const uint *tets, __global const int4 *bface, int max_steps
#define VF_MESH_CELL_SETUP
#endif
#define VF_TF_ARGS __global const real *tf_s, __global const real4 *tf_v, int tf_K
/* VF_AOV (only when an image asks for its AOVs, vfray.api): each fragment also keeps its cell steps, frag_n. */
#ifdef VF_AOV
#define VF_FRAG_AOV_ARGS , __global int *frag_n
#define VF_FRAG_AOV_SETUP fr.n = frag_n;
#else
#define VF_FRAG_AOV_ARGS
#define VF_FRAG_AOV_SETUP
#endif
/* VF_SURFACE (opaque surfaces in the volume, vfray --surface): each pixel's first surface hit, a depth
 * every ray stops at (vf_surface.cl writes it; +inf where no surface is hit). */
#ifdef VF_SURFACE
#define VF_FRAG_SURF_ARGS , __global const real *surf_t
#define VF_FRAG_SURF_SETUP fr.surf_t = surf_t;
#else
#define VF_FRAG_SURF_ARGS
#define VF_FRAG_SURF_SETUP
#endif
#define VF_FRAG_ARGS __global const int *pix_count, __global const int *pix_off, __global int *pix_fill, \
    __global real4 *frag_c, __global real *frag_z, __global int *frag_k VF_FRAG_AOV_ARGS VF_FRAG_SURF_ARGS

/* The fragment buffers: pixel p owns slots pix_off[p] .. + pix_count[p], filled in any order. */
typedef struct {
    __global const int *count, *off;
    __global int *fill;              /* slots taken so far (atomic) */
    __global real4 *c;              /* premultiplied colour, alpha */
    __global real *z;               /* entry depth: the compositing order */
    __global int *k;                 /* the external face: breaks depth ties */
#ifdef VF_AOV
    __global int *n;                 /* the fragment's cell steps (the `steps` AOV) */
#endif
#ifdef VF_SURFACE
    __global const real *surf_t;     /* the pixel's first surface hit: the rays' far end */
#endif
} vf_frags;

/* The structs a trace kernel passes down (m, tf, fr), from VF_MESH_ARGS, VF_TF_ARGS, VF_FRAG_ARGS. */
#define VF_TRACE_SETUP                                                                      \
    vf_mesh m; m.points = points; m.tets = tets; m.bface = bface; m.max_steps = max_steps;  \
    VF_MESH_CELL_SETUP                                                                      \
    vf_tf tf; tf.s = tf_s; tf.v = tf_v; tf.K = tf_K;                                        \
    vf_frags fr; fr.count = pix_count; fr.off = pix_off; fr.fill = pix_fill;                \
    fr.c = frag_c; fr.z = frag_z; fr.k = frag_k; VF_FRAG_AOV_SETUP VF_FRAG_SURF_SETUP

inline void frag_write(const vf_frags *fr, __global int *stats, int p, real t_entry, int b, const vf_acc *acc)
{
    const int slot = atomic_inc(&fr->fill[p]);
    if (slot >= fr->count[p]) { atomic_inc(&stats[VF_STAT_OVERFLOW]); return; }
    const int idx = fr->off[p] + slot;
    /* OpenCL allows expm1 3 ulp: past -1 for an opaque ray, so alpha is held to 1 (a NaN stays NaN) */
    const real alpha = -expm1(-acc->tau);
    fr->c[idx] = (real4)(acc->C, alpha > R(1.0) ? R(1.0) : alpha);
    fr->z[idx] = t_entry;
    fr->k[idx] = b;
#ifdef VF_AOV
    fr->n[idx] = acc->steps;
#endif
}

/* Cast the ray of pixel p through visible (external) face b (Algorithm 1, lines 4-16) and
 * store its fragment; returns the cell steps. */
inline int frag_trace(const vf_mesh *m, const vf_tf *tf, const vf_frags *fr, __constant const vf_camera *cam,
                      const vf_ray *ray, int p, int b, __global int *stats VF_CACHE_PARAM)
{
    vf_acc acc;
#ifdef VF_SURFACE
    const real tfar = fr->surf_t[p];
#else
    const real tfar = VF_INF;
#endif
    const real t_entry = tet_trace(m, tf, ray, cam->scale.z, tfar, b, &acc, stats VF_CACHE_ARG);
    frag_write(fr, stats, p, t_entry, b, &acc);
    return acc.steps;
}

#endif
