/* Face parameters and the face-buffer cache (seed §4 face buffer, §6.2 face buffer cache).
 *
 * The face parameters of an exit face are what a ray needs to cross it: the face's normal
 * n and the scalar's gradient g in its plane (the plane equation of the paper's VF-Ray,
 * held relative to a vertex).  Without a cache (VF_CACHE_SIZE == 0) orthographic
 * rays do not form them at all: depth and scalar come from barycentric weights the edge
 * tests already produced, which is cheaper than any cache lookup; perspective rays form
 * them per step (vf_tet.h says why).  With a cache, a fixed-size hash
 * table keyed by the face keeps them (a face is the pair of tets it separates, or a tet and
 * its slot on the boundary); a collision overwrites the old entry; a tag (the
 * visible face or tile set) makes entries of an earlier visible set count as flushed.
 * Shared caches (several work-items, one table) are guarded by a seqlock on the key. */
#ifndef VF_CACHE_H
#define VF_CACHE_H
#pragma OPENCL FP_CONTRACT OFF
#include "vf_camera.h"   /* cam_dot, vf_ray */
#include "vf_inline.h"
#include "vf_real.h"

#ifndef VF_CACHE_SIZE
#define VF_CACHE_SIZE 0
#endif

/* Face parameters from the three world-space vertices: the normal n and the scalar
 * gradient g in the face's plane; false for a zero-area face. */
VF_INLINE bool face_params(real4 X, real4 Y, real4 Dv, real4 *plane, real4 *grad)
{
    const real3 e1 = Y.xyz - X.xyz, e2 = Dv.xyz - X.xyz;
    const real3 n = cam_cross(e1, e2);
    const real nn = cam_dot(n, n);
    if (!(nn > R(0.0))) return false;
    const real3 g = ((Y.w - X.w) * cam_cross(e2, n) + (Dv.w - X.w) * cam_cross(n, e1)) / nn;
    *plane = (real4)(n, nn);
    *grad = (real4)(g, R(0.0));
    return true;
}

/* Depth and scalar where the ray crosses the face (ix, iy, id), from its world (or projected)
 * plane, evaluated from one of the face's vertices so the result keeps its precision far from
 * the origin.  Projected rays take X's frame coordinates px: with X - o = x u + y v + z d,
 * t = z + (x n.u + y n.v) / n.d and s = s_X + (t - z) g.d - x g.u - y g.v.  World rays take a
 * vertex P of the face itself, relative to the depth origin oz: with q = P - oz,
 * t = q.n / n.d and s = s_P + t g.d - q.g.  A frame coordinate of a far vertex carries
 * eps |P - eye| (x and y are measured from the eye, bitwise as the topology needs them), which
 * n.u / n.d multiplies into every exit depth; q reaches no farther than the ray's path in the
 * mesh, so the depth then carries eps |q| / cos (through x and y, a 1:820 slab 71 diameters away loses 0.5 % of
 * its alpha: tests/test_extremes.py::test_far_slab_depths_from_the_entry_point).  Faces seen
 * nearly edge-on give false (the barycentric path then). */
VF_INLINE bool face_plane_eval(const vf_ray *ray, real4 plane, real4 grad, vf_pv px, real4 P, real *t_out,
                               real *s_out)
{
    const real nd = ray_dd(ray, plane.xyz);
    /* |cos| < 1/64: too oblique for the plane.  (At 0.1, a needle's wall crossed at 5 degrees fell
     * back to weights of vertices 400 lengths away and lost 3/4 of its chord; the range check
     * in vf_tet.h still catches a plane gone wrong.) */
    if (!(nd * nd > R(0x1p-12) * plane.w)) return false;
    if (!ray->projected) {
        const real3 q = P.xyz - ray->oz;
        const real t = cam_dot(q, plane.xyz) / nd;
        *t_out = t;
        *s_out = P.w + t * cam_dot(grad.xyz, ray->d) - cam_dot(q, grad.xyz);
        return true;
    }
    /* dt = t - z from X's own frame offsets: no difference of two large depths */
    const real dt = (px.x * ray_du(ray, plane.xyz) + px.y * ray_dv(ray, plane.xyz)) / nd;
    *t_out = px.z + dt;
    *s_out = px.s + dt * ray_dd(ray, grad.xyz) - px.x * ray_du(ray, grad.xyz) - px.y * ray_dv(ray, grad.xyz);
    return true;
}

/* The face's parameters in ascending vertex-id order: they are then a function of the face
 * alone, whichever ray (or direction) computes them, so no image depends on the order in which
 * work-items filled the cache, and the cached and uncached paths agree bitwise. */
VF_INLINE bool face_params_sorted(__global const real4 *points, int ix, int iy, int id, real4 *plane, real4 *grad)
{
    const int lo = min(ix, min(iy, id)), hi = max(ix, max(iy, id)), md = ix + iy + id - lo - hi;
    return face_params(points[lo], points[md], points[hi], plane, grad);
}

/* The exit face's crossing from its plane, without the cache (perspective rays, vf_tet.h); px and P
 * as face_plane_eval takes them. */
VF_INLINE bool face_plane_exit(const vf_ray *ray, __global const real4 *points, int ix, int iy, int id, vf_pv px,
                               real4 P, real *t_out, real *s_out)
{
    real4 plane, grad;
    return face_params_sorted(points, ix, iy, id, &plane, &grad)
        && face_plane_eval(ray, plane, grad, px, P, t_out, s_out);
}

/* The entry kernels' side of the cache, the same for all of them and empty without one:
 *   VF_CACHE_KERNEL_PARAMS   the optional kernel parameters, last in the list: the table's
 *                            __local arrays (c_key, c_tag, c_plane, c_grad) and cache_stats
 *                            (hits, misses), which VF_CACHE_CLOSE adds to;
 *   VF_CACHE_OPEN_SHARED(t)  `cache`: the work-group's one table (with VF_CACHE_SHARED
 *                            defined before this header), tagged t and flushed by the whole
 *                            group behind a barrier: every work-item must reach it, so it
 *                            comes before any early return;
 *   VF_CACHE_OPEN_PRIVATE(t) `cache`: this work-item's own slice of VF_CACHE_SIZE entries
 *                            (no VF_CACHE_SHARED), tagged t and flushed;
 *   VF_CACHE_RETAG(t)        a new visible set: entries of other tags count as flushed;
 *   VF_CACHE_CLOSE           adds this work-item's hits and misses to cache_stats.
 * VF_CACHE_PARAM / VF_CACHE_ARG pass `cache` down to walk_step (frag_trace, vf_frame.h). */
#if VF_CACHE_SIZE == 0

#define VF_CACHE_PARAM
#define VF_CACHE_ARG
#define VF_CACHE_KERNEL_PARAMS
#define VF_CACHE_OPEN_SHARED(t)
#define VF_CACHE_OPEN_PRIVATE(t)
#define VF_CACHE_RETAG(t)
#define VF_CACHE_CLOSE

#else

typedef struct {
    __local volatile int *key;   /* face id, -1 empty, -2 being written */
    __local int *tag;
    __local real4 *plane;       /* n.xyz, k */
    __local real4 *grad;        /* g.xyz, and the key's second half (cache_key_word) */
    int cur_tag;
    int hits, misses;            /* this work-item's lookups */
} vf_cache;

#define VF_CACHE_PARAM , vf_cache *cache
#define VF_CACHE_ARG , cache
#define VF_CACHE_KERNEL_PARAMS , __local int *c_key, __local int *c_tag, __local real4 *c_plane, \
    __local real4 *c_grad, __global int *cache_stats

VF_INLINE void cache_open(vf_cache *c, __local int *key, __local int *tag, __local real4 *plane, __local real4 *grad,
                       int cur_tag)
{
    c->key = key; c->tag = tag; c->plane = plane; c->grad = grad;
    c->cur_tag = cur_tag;
    c->hits = 0; c->misses = 0;
}

#ifdef VF_CACHE_SHARED
#define VF_CACHE_OPEN_SHARED(t)                                                                 \
    vf_cache cache_;                                                                            \
    vf_cache *cache = &cache_;                                                                  \
    cache_open(cache, c_key, c_tag, c_plane, c_grad, (t));                                      \
    for (int e_ = get_local_id(0); e_ < VF_CACHE_SIZE; e_ += get_local_size(0)) c_key[e_] = -1; \
    barrier(CLK_LOCAL_MEM_FENCE);
#else
#define VF_CACHE_OPEN_PRIVATE(t)                                                            \
    vf_cache cache_;                                                                        \
    vf_cache *cache = &cache_;                                                              \
    {                                                                                       \
        const int o_ = get_local_id(0) * VF_CACHE_SIZE;                                     \
        cache_open(cache, c_key + o_, c_tag + o_, c_plane + o_, c_grad + o_, (t));          \
    }                                                                                       \
    for (int e_ = 0; e_ < VF_CACHE_SIZE; ++e_) cache->key[e_] = -1;
#endif

#define VF_CACHE_RETAG(t) cache->cur_tag = (t);
#define VF_CACHE_CLOSE                        \
    atomic_add(&cache_stats[0], cache->hits); \
    atomic_add(&cache_stats[1], cache->misses);

/* The key's second half rides in grad.w: its bits in float32, its value (exact) in float64. */
#ifdef VF_DOUBLE
#define cache_key_word(k) ((double)(k))
#define cache_word_key(w) ((int)(w))
#else
#define cache_key_word(k) as_float(k)
#define cache_word_key(w) as_int(w)
#endif

VF_INLINE uint cache_slot(int key) { return ((uint)key * 2654435761u) >> (32 - VF_CACHE_LOG2); }


VF_INLINE bool cache_lookup(vf_cache *c, int key, int key2, real4 *plane, real4 *grad)
{
    const uint h = cache_slot(key ^ key2);
    const int k1 = c->key[h];
    if (k1 != key || c->tag[h] != c->cur_tag) return false;
    *plane = c->plane[h];
    *grad = c->grad[h];
    if (cache_word_key(grad->w) != key2) return false;
#ifdef VF_CACHE_SHARED
    mem_fence(CLK_LOCAL_MEM_FENCE);
    if (c->key[h] != k1) return false; /* overwritten while we read it */
#endif
    return true;
}

VF_INLINE void cache_store(vf_cache *c, int key, int key2, real4 plane, real4 grad)
{
    const uint h = cache_slot(key ^ key2);
    grad.w = cache_key_word(key2);
#ifdef VF_CACHE_SHARED
    const int old = c->key[h];
    if (old == -2 || atomic_cmpxchg((__local int *)&c->key[h], old, -2) != old) return; /* another writer */
    c->tag[h] = c->cur_tag; c->plane[h] = plane; c->grad[h] = grad;
    mem_fence(CLK_LOCAL_MEM_FENCE);
    atomic_xchg((__local int *)&c->key[h], key);
#else
    c->key[h] = key; c->tag[h] = c->cur_tag; c->plane[h] = plane; c->grad[h] = grad;
#endif
}




/* The same through the cache.  The face is tet T's slot loc, its neighbour n (-1: none);
 * points are world or projected (vf_ray.projected), the parameters then in that frame. */
VF_INLINE void cache_exit(vf_cache *c, const vf_ray *ray, __global const real4 *points, int T, int loc, int n,
                       int ix, int iy, int id, vf_pv px, real4 P, real *t_out, real *s_out, bool *ok)
{
    /* both sides name one face: (lower tet, higher tet), or (tet, -1 - slot) on the boundary */
    const int key = n >= 0 ? min(T, n) : T, key2 = n >= 0 ? max(T, n) : -1 - loc;
    real4 plane, grad;
    if (cache_lookup(c, key, key2, &plane, &grad)) {
        ++c->hits;
    } else {
        ++c->misses;
        if (!face_params_sorted(points, ix, iy, id, &plane, &grad)) { *ok = false; return; }
        cache_store(c, key, key2, plane, grad);
    }
    *ok = face_plane_eval(ray, plane, grad, px, P, t_out, s_out);
}

#endif
#endif
