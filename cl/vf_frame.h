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
/* VF_AOV (only when an image asks for its AOVs, vfray.api): each fragment also keeps its cell steps, frag_n, and
 * its first opaque layer's depth, frag_h (+inf: none). */
#ifdef VF_AOV
#define VF_FRAG_AOV_ARGS , __global int *frag_n, __global real *frag_h
#define VF_FRAG_AOV_SETUP fr.n = frag_n; fr.h = frag_h;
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
/* VF_CLIP (vfray --clip, --clip-box): the frame's clip planes, (n, D) each in the device's frame, keeping
 * the points with n.p <= D; every ray's interval is cut to what all of them keep (frag_limits). */
#ifdef VF_CLIP
#define VF_FRAG_CLIP_ARGS , __constant const real4 *clip, int n_clip
#define VF_FRAG_CLIP_SETUP fr.clip = clip; fr.n_clip = n_clip;
#else
#define VF_FRAG_CLIP_ARGS
#define VF_FRAG_CLIP_SETUP
#endif
/* VF_SHADE (vfray --shade): the light, vf_shade.h's model: K = (ambient, diffuse, specular, power), N the power
 * as an integer (-1: not one), LIGHT = (the direction the light travels, 1), or 0 for the headlight. */
#ifdef VF_SHADE
#define VF_FRAG_SHADE_ARGS , real4 shade_k, int shade_n, real4 shade_light
#define VF_FRAG_SHADE_SETUP fr.shade_k = shade_k; fr.shade_n = shade_n; fr.shade_light = shade_light;
#else
#define VF_FRAG_SHADE_ARGS
#define VF_FRAG_SHADE_SETUP
#endif
/* VF_ISO (vfray --iso): the isovalues, vf_iso.h's table, and how many */
#ifdef VF_ISO
#define VF_FRAG_ISO_ARGS , __constant const real4 *iso, int n_iso
#define VF_FRAG_ISO_SETUP fr.iso = iso; fr.n_iso = n_iso;
#else
#define VF_FRAG_ISO_ARGS
#define VF_FRAG_ISO_SETUP
#endif
#define VF_FRAG_ARGS __global const int *pix_count, __global const int *pix_off, __global int *pix_fill, \
    __global real4 *frag_c, __global real *frag_z, __global int *frag_k VF_FRAG_AOV_ARGS VF_FRAG_SURF_ARGS \
    VF_FRAG_CLIP_ARGS VF_FRAG_SHADE_ARGS VF_FRAG_ISO_ARGS

/* The fragment buffers: pixel p owns slots pix_off[p] .. + pix_count[p], filled in any order. */
typedef struct {
    __global const int *count, *off;
    __global int *fill;              /* slots taken so far (atomic) */
    __global real4 *c;              /* premultiplied colour, alpha */
    __global real *z;               /* entry depth: the compositing order */
    __global int *k;                 /* the external face: breaks depth ties */
#ifdef VF_AOV
    __global int *n;                 /* the fragment's cell steps (the `steps` AOV) */
    __global real *h;                /* its first opaque layer's depth (the `hit` AOV; +inf: none) */
#endif
#ifdef VF_SURFACE
    __global const real *surf_t;     /* the pixel's first surface hit: the rays' far end */
#endif
#ifdef VF_CLIP
    __constant const real4 *clip;    /* the clip planes (n, D): n.p <= D is kept */
    int n_clip;
#endif
#ifdef VF_SHADE
    real4 shade_k, shade_light;      /* the light (VF_FRAG_SHADE_ARGS) */
    int shade_n;
#endif
#ifdef VF_ISO
    __constant const real4 *iso;     /* the isovalues (vf_iso.h) */
    int n_iso;
#endif
} vf_frags;

/* The structs a trace kernel passes down (m, tf, fr), from VF_MESH_ARGS, VF_TF_ARGS, VF_FRAG_ARGS. */
#define VF_TRACE_SETUP                                                                      \
    vf_mesh m; m.points = points; m.tets = tets; m.bface = bface; m.max_steps = max_steps;  \
    VF_MESH_CELL_SETUP                                                                      \
    vf_tf tf; tf.s = tf_s; tf.v = tf_v; tf.K = tf_K;                                        \
    vf_frags fr; fr.count = pix_count; fr.off = pix_off; fr.fill = pix_fill;                \
    fr.c = frag_c; fr.z = frag_z; fr.k = frag_k; VF_FRAG_AOV_SETUP VF_FRAG_SURF_SETUP VF_FRAG_CLIP_SETUP \
    VF_FRAG_SHADE_SETUP VF_FRAG_ISO_SETUP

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
    fr->h[idx] = acc->hit;
#endif
}

/* The depths of pixel p's RAY that are integrated, in its original depths: from the frame's clip depth TMIN
 * to the pixel's first surface hit (VF_SURFACE), both cut to what every clip plane keeps (VF_CLIP,
 * clip_interval). */
#ifdef VF_CLIP
/* LIM (lo, hi) cut to the depths of RAY that all N planes of CLIP keep: its points are o + t d, so each plane
 * bounds t on one side, or keeps all or nothing of a ray parallel to it.  The surfaces' hits are kept by the
 * same test (vf_surface.cl), so a surface and the volume are cut alike. */
VF_INLINE real2 clip_interval(__constant const real4 *clip, int n, const vf_ray *ray, real2 lim)
{
    for (int i = 0; i < n; ++i) {
        const real4 P = clip[i];
        const real a = cam_dot(P.xyz, ray->d), b = P.w - cam_dot(P.xyz, ray->o);
        if (a > R(0.0)) lim.y = fmin(lim.y, b / a);
        else if (a < R(0.0)) lim.x = fmax(lim.x, b / a);
        else if (b < R(0.0)) lim.y = -VF_INF;
    }
    return lim;
}
#endif

VF_INLINE real2 frag_limits(const vf_frags *fr, const vf_ray *ray, int p, real tmin)
{
    real2 lim = (real2)(tmin, VF_INF);
#ifdef VF_SURFACE
    lim.y = fr->surf_t[p];
#endif
#ifdef VF_CLIP
    lim = clip_interval(fr->clip, fr->n_clip, ray, lim);
#endif
    return lim;
}

/* Enter pixel p's ray into the mesh through visible (external) face b, limited as frag_limits says; false
 * when nothing of its walk is integrated (the fragment is then the empty one walk_enter leaves in w). */
VF_INLINE bool frag_enter(vf_walk *w, const vf_mesh *m, const vf_tf *tf, const vf_frags *fr,
                          __constant const vf_camera *cam, const vf_ray *ray, int p, int b)
{
    const real2 lim = frag_limits(fr, ray, p, cam->scale.z);
#ifdef VF_SHADE
    shade_vectors(ray, fr->shade_light, &w->sl, &w->sh);
    w->sk = fr->shade_k; w->sn = fr->shade_n;
    w->acc.shade = (real2)(R(1.0), R(0.0));
#endif
#ifdef VF_ISO
    w->iso = fr->iso; w->n_iso = fr->n_iso;
#endif
    return walk_begin(w, m, tf, ray, lim.x, lim.y, b);
}

/* Cast the ray of pixel p through visible (external) face b (Algorithm 1, lines 4-16) and
 * store its fragment; returns the cell steps. */
inline int frag_trace(const vf_mesh *m, const vf_tf *tf, const vf_frags *fr, __constant const vf_camera *cam,
                      const vf_ray *ray, int p, int b, __global int *stats VF_CACHE_PARAM)
{
    vf_walk w;
    if (frag_enter(&w, m, tf, fr, cam, ray, p, b))
        while (walk_step(&w, m, tf, stats VF_CACHE_ARG)) {}
    frag_write(fr, stats, p, w.t_entry, b, &w.acc);
    return w.acc.steps;
}

#endif
