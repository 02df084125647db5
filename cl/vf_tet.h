/* VF-Ray traversal core (seed §4, Algorithm 1) shared by every scheduler's entry kernel.
 *
 * A ray enters through a visible face, and FindNextFace picks the exit among the other
 * three faces of the tet from the signs of the three new edges (new vertex D to the
 * entry face's A, B, C).  Those signs are exact (vf_camera.h), so for the perturbed ray
 * exactly two faces of any tet are crossed: the step never loses or doubles a ray, on
 * shared edges, vertices, zero-volume tets or rays running along edges.  Scalar and depth
 * at the exit come from barycentric weights on the exit face (the "face parameters",
 * recomputed here or fetched from the face-buffer cache) and are carried forward, so
 * adjacent segments meet exactly.  Each segment is integrated exactly (seg_integrate,
 * vf_integrate.h). */
#ifndef VF_TET_H
#define VF_TET_H
#pragma OPENCL FP_CONTRACT OFF
#include "vf_inline.h"

#include "vf_camera.h"
#include "vf_mesh.h"
#include "vf_tf.h"
#include "vf_integrate.h"
#include "vf_cache.h"
#include "vf_stats.h"

/* ln(1e4): early ray termination once alpha >= 1 - 1e-4 */
#define VF_TAU_STOP 9.21034037f

/* One ray's walk through the mesh: where it is (tet T, entry face (A, B, C) with its
 * projected vertices and edge functions, depth and scalar at the entry point) and what it
 * has gathered (acc).  A walk is entered once and stepped until it ends.  (Several walks in
 * flight per work-item, stepped in turn, were measured slower on PoCL: 207-312 against
 * 125-192 cycles a step, the lanes' state spilled; docs/results.md.) */
typedef struct {
    vf_ray ray;         /* on the world path: depths re-based on the entry point */
    int T;              /* the current tet */
    int A, B, C;        /* entry face, CCW as the ray sees it */
    int D;              /* T's fourth vertex, and its position (loaded ahead: see walk_step) */
    float4 PD;
    vf_pv pa, pb, pc;
    float eAB, eBC, eCA;
    float t_in, s_in;   /* depth and scalar where the ray entered T */
    float tmin;         /* clip depth (perspective: the eye), in the walk's depths */
    float t_entry;      /* depth where the ray entered the mesh: the fragment's compositing order */
    vf_acc acc;
} vf_walk;

/* Enter the mesh through external face b (an index into m->bface), which the caller found
 * covering the ray with the entering (CCW) orientation. */
VF_INLINE void walk_enter(vf_walk *w, const vf_mesh *m, const vf_tf *tf, const vf_ray *ray0, float tmin, int b)
{
    const int4 bf = m->bface[b];
    w->T = bf.w;
    w->A = bf.x; w->B = bf.y; w->C = bf.z;
    w->D = tet_xor(m, w->T) ^ w->A ^ w->B ^ w->C;   /* the new vertex (vf_mesh.h) */
    w->PD = m->points[w->D];
    w->ray = *ray0;
    vf_pv pa = ray_project(ray0, m->points[w->A]), pb = ray_project(ray0, m->points[w->B]),
          pc = ray_project(ray0, m->points[w->C]);
    float eAB, eBC, eCA;
    ray_esign(pa, pb, &eAB); ray_esign(pb, pc, &eBC); ray_esign(pc, pa, &eCA);
    const float S = eBC + eCA + eAB;
    float t_in = S != 0.0f ? (eBC * pa.z + eCA * pb.z + eAB * pc.z) / S : (pa.z + pb.z + pc.z) / 3.0f;
    const float s_in = S != 0.0f ? (eBC * pa.s + eCA * pb.s + eAB * pc.s) / S : (pa.s + pb.s + pc.s) / 3.0f;
    w->t_entry = t_in;
    if (!ray0->projected) {
        /* Re-base depths on the entry point: (P - oz).d is then small along the whole segment,
         * so differences of depths (cell lengths) keep float32 precision.  x and y, which make
         * every topological decision, still come from the original origin (bitwise as in scan).
         * (Projected frames measure depth from the origin plane just behind the mesh already.) */
        w->ray.oz = ray0->o + t_in * ray0->d;
        pa = ray_project(&w->ray, m->points[w->A]); pb = ray_project(&w->ray, m->points[w->B]);
        pc = ray_project(&w->ray, m->points[w->C]);
        const float t_base = t_in;
        t_in = S != 0.0f ? (eBC * pa.z + eCA * pb.z + eAB * pc.z) / S : (pa.z + pb.z + pc.z) / 3.0f;
        tmin -= t_base;
    }
    w->pa = pa; w->pb = pb; w->pc = pc;
    w->eAB = eAB; w->eBC = eBC; w->eCA = eCA;
    w->t_in = t_in; w->s_in = s_in; w->tmin = tmin;
    w->acc.C = (float3)(0.0f);
    w->acc.T = 1.0f;
    w->acc.tau = 0.0f;
    tf_enter(tf, &w->acc.iv, tf_locate(tf, s_in));
    w->acc.v = tf_at(&w->acc.iv, s_in);
    w->acc.steps = 0;
}

/* One cell step (FindNextFace, the exit face's parameters, the segment's integral); false once
 * the walk has ended: the ray left the mesh or became opaque, or (counted in stats) hit the
 * step bound or found no exit. */
VF_INLINE bool walk_step(vf_walk *w, const vf_mesh *m, const vf_tf *tf, __global int *stats VF_CACHE_PARAM)
{
    vf_acc *acc = &w->acc;
    if (acc->steps >= m->max_steps) { atomic_inc(&stats[VF_STAT_BOUND]); return false; }
    acc->steps++;
    const vf_ray *ray = &w->ray;
    const int A = w->A, B = w->B, C = w->C, T = w->T;
    const vf_pv pa = w->pa, pb = w->pb, pc = w->pc;
    /* FindNextFace: the new vertex D against the entry face (A, B, C), sigma = +1 */
    const int D = w->D;
    const vf_pv pd = ray_project(ray, w->PD);
    float eDA, eDB, eDC;
    const int sA = ray_esign(pd, pa, &eDA), sB = ray_esign(pd, pb, &eDB), sC = ray_esign(pd, pc, &eDC);
    /* exactly one of the three holds for the perturbed ray (vf_camera.h); selects, not
     * branches: the exit face is data-dependent and would mispredict every step */
    const bool e0 = sA == 1 && sB == -1;   /* exit (A, B, D), opposite C */
    const bool e1 = sB == 1 && sC == -1;   /* exit (B, C, D), opposite A */
    const bool e2 = sC == 1 && sA == -1;   /* exit (C, A, D), opposite B */
    if (!(e0 || e1 || e2)) { atomic_inc(&stats[VF_STAT_LOST]); return false; }
    const int opp = e0 ? C : e1 ? A : B;
    const int X = e0 ? A : e1 ? B : C, Y = e0 ? B : e1 ? C : A;
    const vf_pv px = e0 ? pa : e1 ? pb : pc, py = e0 ? pb : e1 ? pc : pa;
    /* barycentric weights on the exit face (X, Y, D): the edge function of the opposite edge */
    const float lA = e0 ? -eDB : e1 ? -eDC : -eDA;   /* E(Y -> D) */
    const float lB = e0 ? eDA : e1 ? eDB : eDC;      /* E(D -> X) */
    const float lD = e0 ? w->eAB : e1 ? w->eBC : w->eCA;   /* E(X -> Y) */
    /* exit face parameters: depth and scalar where the ray crosses it */
    const int loc = tet_slot(opp, X, Y, D);
    const int n = tet_neighbour(m, T, loc);
    float t_out, s_out;
#if VF_CACHE_SIZE > 0
    bool ok;
    cache_exit(cache, ray, m->points, T, loc, n, X, Y, D, px, &t_out, &s_out, &ok);
    /* the crossing lies on the face: a plane evaluation outside its depth and scalar range
     * (a sliver's ill-conditioned normal) is not used */
    ok = ok && t_out >= fmin(px.z, fmin(py.z, pd.z)) && t_out <= fmax(px.z, fmax(py.z, pd.z))
            && s_out >= fmin(px.s, fmin(py.s, pd.s)) && s_out <= fmax(px.s, fmax(py.s, pd.s));
    if (!ok) VF_BARY(px, py, pd, lA, lB, lD, t_out, s_out);
#else
    VF_BARY(px, py, pd, lA, lB, lD, t_out, s_out);
#endif
    t_out = fmax(t_out, w->t_in);  /* rays are monotone; guards rounding on slivers */
    /* The next step's loads (the next tet's XOR, then its new vertex) are issued before this
     * segment's integral, whose arithmetic then runs while they are in flight: one ray's steps
     * are otherwise a chain of load -> decide -> integrate -> load.  On the boundary (n < 0)
     * they read tet 0 and vertex 0, always in range, and are not used. */
    const int D_next = n >= 0 ? (tet_xor(m, max(n, 0)) ^ X ^ Y ^ D) : 0;
    const float4 P_next = m->points[D_next];
#ifdef VF_PROFILE_NO_INTEGRATION   /* profiling only (scripts/profile): traversal alone */
    acc->tau += 1e-6f * (t_out - w->t_in);
#else
    seg_integrate(tf, acc, w->t_in, w->s_in, t_out, s_out, w->tmin);
#endif
    if (acc->tau >= VF_TAU_STOP || n < 0) return false;
    /* the exit face becomes the entry face (A, B, C) := (X, Y, D) */
    w->A = X; w->B = Y; w->C = D;
    w->pa = px; w->pb = py; w->pc = pd;
    w->eAB = lD; w->eBC = lA; w->eCA = lB;
    w->t_in = t_out; w->s_in = s_out;
    w->T = n;
    w->D = D_next;
    w->PD = P_next;
    return true;
}

/* Trace one ray through the mesh from external face b to its end.  Returns the entry depth;
 * acc holds colour, optical depth and steps.  stats: VF_STAT_* slots. */
VF_INLINE float tet_trace(const vf_mesh *m, const vf_tf *tf, const vf_ray *ray0, float tmin, int b,
                       vf_acc *acc, __global int *stats VF_CACHE_PARAM)
{
    vf_walk w;
    walk_enter(&w, m, tf, ray0, tmin, b);
    while (walk_step(&w, m, tf, stats VF_CACHE_ARG)) {}
    *acc = w.acc;
    return w.t_entry;
}

#endif
