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

#define VF_MESH_ARGS __global const float4 *points, __global const int4 *tets, __global const int *nbr, int max_steps
#define VF_TF_ARGS __global const float *tf_s, __global const float4 *tf_v, int tf_K
#define VF_FRAG_ARGS __global const int *pix_count, __global const int *pix_off, __global int *pix_fill, \
    __global float4 *frag_c, __global float *frag_z, __global int *frag_k
#define VF_SETUP_MESH_TF                                  \
    vf_mesh m; m.points = points; m.tets = tets; m.nbr = nbr; m.max_steps = max_steps; \
    vf_tf tf; tf.s = tf_s; tf.v = tf_v; tf.K = tf_K;

inline void frag_write(VF_FRAG_ARGS, __global int *stats, int p, float t_entry, int hf, const vf_acc *acc)
{
    const int slot = atomic_inc(&pix_fill[p]);
    if (slot >= pix_count[p]) { atomic_inc(&stats[VF_STAT_OVERFLOW]); return; }
    const int idx = pix_off[p] + slot;
    frag_c[idx] = (float4)(acc->C, -expm1(-acc->tau));
    frag_z[idx] = t_entry;
    frag_k[idx] = hf;
}

/* Cast the ray of pixel p through visible face hf and store its fragment; returns the
 * cell steps and adds the face-buffer cache hits and misses. */
inline int ray_cast(const vf_mesh *m, const vf_tf *tf, __constant const vf_camera *cam, const vf_ray *ray,
                    int p, int hf, VF_FRAG_ARGS, __global int *stats VF_CACHE_PARAM, int *hits, int *misses)
{
    vf_acc acc;
    const float t_entry = tet_trace(m, tf, ray, cam->scale.z, hf, &acc, stats VF_CACHE_ARG);
    frag_write(pix_count, pix_off, pix_fill, frag_c, frag_z, frag_k, stats, p, t_entry, hf, &acc);
    *hits += acc.hits;
    *misses += acc.misses;
    return acc.steps;
}

#endif
