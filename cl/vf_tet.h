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

#include "vf_camera.h"
#include "vf_mesh.h"
#include "vf_tf.h"
#include "vf_integrate.h"
#include "vf_cache.h"
#include "vf_stats.h"

/* ln(1e4): early ray termination once alpha >= 1 - 1e-4 */
#define VF_TAU_STOP 9.21034037f

/* Trace one ray through the mesh from external face b (an index into m->bface), which the
 * caller found covering the ray with the entering (CCW) orientation.  Returns the entry
 * depth; acc holds colour, optical depth and steps.  stats: VF_STAT_* slots. */
inline float tet_trace(const vf_mesh *m, const vf_tf *tf, const vf_ray *ray0, float tmin, int b,
                       vf_acc *acc, __global int *stats VF_CACHE_PARAM)
{
    const int4 bf = m->bface[b];
    int T = bf.w;
    int A = bf.x, B = bf.y, C = bf.z;
    int x = tet_xor(m, T);
    const vf_ray *ray = ray0;
    vf_pv pa = ray_project(ray, m->points[A]), pb = ray_project(ray, m->points[B]),
          pc = ray_project(ray, m->points[C]);
    float eAB, eBC, eCA;
    ray_esign(pa, pb, &eAB); ray_esign(pb, pc, &eBC); ray_esign(pc, pa, &eCA);
    float S = eBC + eCA + eAB;
    float t_in = S != 0.0f ? (eBC * pa.z + eCA * pb.z + eAB * pc.z) / S : (pa.z + pb.z + pc.z) / 3.0f;
    float s_in = S != 0.0f ? (eBC * pa.s + eCA * pb.s + eAB * pc.s) / S : (pa.s + pb.s + pc.s) / 3.0f;
    const float t_entry = t_in;
#if !VF_PROJECTED
    /* Re-base depths on the entry point: (P - oz).d is then small along the whole segment,
     * so differences of depths (cell lengths) keep float32 precision.  x and y, which make
     * every topological decision, still come from the original origin (bitwise as in scan).
     * (Projected frames measure depth from the origin plane just behind the mesh already.) */
    vf_ray rz = *ray0;
    rz.oz = ray0->o + t_entry * ray0->d;
    ray = &rz;
    pa = ray_project(ray, m->points[A]); pb = ray_project(ray, m->points[B]); pc = ray_project(ray, m->points[C]);
    t_in = S != 0.0f ? (eBC * pa.z + eCA * pb.z + eAB * pc.z) / S : (pa.z + pb.z + pc.z) / 3.0f;
    tmin -= t_entry;
#endif
    acc->C = (float3)(0.0f);
    acc->T = 1.0f;
    acc->tau = 0.0f;
    tf_enter(tf, &acc->iv, tf_locate(tf, s_in));
    acc->v = tf_at(&acc->iv, s_in);
    acc->steps = 0;
    for (;;) {
        if (acc->steps >= m->max_steps) { atomic_inc(&stats[VF_STAT_BOUND]); break; }
        acc->steps++;
        /* FindNextFace: the new vertex D against the entry face (A, B, C), sigma = +1 */
        const int D = x ^ A ^ B ^ C;   /* the new vertex (vf_mesh.h) */
        const vf_pv pd = ray_project(ray, m->points[D]);
        float eDA, eDB, eDC;
        const int sA = ray_esign(pd, pa, &eDA), sB = ray_esign(pd, pb, &eDB), sC = ray_esign(pd, pc, &eDC);
        /* exactly one of the three holds for the perturbed ray (vf_camera.h); selects, not
         * branches: the exit face is data-dependent and would mispredict every step */
        const bool e0 = sA == 1 && sB == -1;   /* exit (A, B, D), opposite C */
        const bool e1 = sB == 1 && sC == -1;   /* exit (B, C, D), opposite A */
        const bool e2 = sC == 1 && sA == -1;   /* exit (C, A, D), opposite B */
        if (!(e0 || e1 || e2)) { atomic_inc(&stats[VF_STAT_LOST]); break; }
        const int opp = e0 ? C : e1 ? A : B;
        const int X = e0 ? A : e1 ? B : C, Y = e0 ? B : e1 ? C : A;
        const vf_pv px = e0 ? pa : e1 ? pb : pc, py = e0 ? pb : e1 ? pc : pa;
        /* barycentric weights on the exit face (X, Y, D): the edge function of the opposite edge */
        const float lA = e0 ? -eDB : e1 ? -eDC : -eDA;   /* E(Y -> D) */
        const float lB = e0 ? eDA : e1 ? eDB : eDC;      /* E(D -> X) */
        const float lD = e0 ? eAB : e1 ? eBC : eCA;      /* E(X -> Y) */
        /* the exit face becomes the entry face (A, B, C) := (X, Y, D) */
        eAB = lD; eBC = lA; eCA = lB;
        A = X; B = Y;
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
        t_out = fmax(t_out, t_in);  /* rays are monotone; guards rounding on slivers */
#ifdef VF_PROFILE_NO_INTEGRATION   /* profiling only (scripts/profile): traversal alone */
        acc->tau += 1e-6f * (t_out - t_in);
#else
        seg_integrate(tf, acc, t_in, s_in, t_out, s_out, tmin);
#endif
        if (acc->tau >= VF_TAU_STOP || n < 0) break;
        pa = px; pb = py; pc = pd; C = D;
        t_in = t_out; s_in = s_out;
        T = n;
        x = tet_xor(m, T);
    }
    return t_entry;
}

#endif
