/* VF-Ray traversal core (seed §4, Algorithm 1) shared by every scheduler's entry kernel.
 *
 * A ray enters through a visible face, and FindNextFace picks the exit among the other
 * three faces of the tet from the signs of the three new edges (new vertex D to the
 * entry face's A, B, C).  Those signs are exact (vf_camera.h), so for the perturbed ray
 * exactly two faces of any tet are crossed: the step never loses or doubles a ray, on
 * shared edges, vertices, zero-volume tets or rays running along edges.  Scalar and depth
 * at the exit come from barycentric weights on the exit face (orthographic rays) or from its
 * plane (the "face parameters": perspective rays, and every ray with the face-buffer cache),
 * and are carried forward, so adjacent segments meet exactly.  Where the exit (or entry) face
 * is seen edge-on and its weights are rounding noise, the depth is bounded by the tet's other
 * faces and the scalar follows the tet's field (walk_exit_bounded, walk_enter_bounded).  Each
 * segment is integrated exactly (seg_integrate, vf_integrate.h). */
#ifndef VF_TET_H
#define VF_TET_H
#pragma OPENCL FP_CONTRACT OFF
#include "vf_inline.h"
#include "vf_real.h"

#include "vf_camera.h"
#include "vf_mesh.h"
#include "vf_tf.h"
#include "vf_integrate.h"
#include "vf_cache.h"
#include "vf_stats.h"
#include "vf_shade.h"

/* VF_BARY: the depth and scalar where a ray crosses a face, from the face's three projected vertices
 * (px, py, pd) and the ray's edge functions against its edges (lX, lY, lD): barycentric weights; the
 * centroid where they vanish together (a ray through the face's edge-on line).  The walk's entries and
 * exits and the surfaces' hits (vf_surface.cl) share it. */
#define VF_BARY(px, py, pd, lX, lY, lD, t_out, s_out)                                     \
    {                                                                                     \
        const real S_ = lX + lY + lD;                                                     \
        if (S_ != R(0.0)) {                                                               \
            const real iS_ = R(1.0) / S_;                                                 \
            t_out = (lX * px.z + lY * py.z + lD * pd.z) * iS_;                            \
            s_out = (lX * px.s + lY * py.s + lD * pd.s) * iS_;                            \
        } else {                                                                          \
            t_out = (px.z + py.z + pd.z) / R(3.0);                                        \
            s_out = (px.s + py.s + pd.s) / R(3.0);                                        \
        }                                                                                 \
    }

/* VF_FAR: walks end at a far depth of their own (vf_walk.tfar): the pixel's first surface hit (VF_SURFACE),
 * where the clip planes' interval ends (VF_CLIP) */
#if defined(VF_SURFACE) || defined(VF_CLIP)
#define VF_FAR
#endif

#ifdef VF_ISO
#include "vf_iso.h"
#endif

/* The crossing lies on the face: a plane evaluation outside the face's depth and scalar range
 * (a sliver's ill-conditioned normal) is not used. */
VF_INLINE bool on_face(vf_pv p0, vf_pv p1, vf_pv p2, real t, real s)
{
    return t >= fmin(p0.z, fmin(p1.z, p2.z)) && t <= fmax(p0.z, fmax(p1.z, p2.z))
        && s >= fmin(p0.s, fmin(p1.s, p2.s)) && s <= fmax(p0.s, fmax(p1.s, p2.s));
}

/* Trust in barycentric weights (l0, l1, l2) of the ray's crossing of the face (P0, P1, P2):
 * the point they give must project onto the ray (the origin of its frame) to within 2^-12 of
 * the face's size.  Weights fail this only when the face is seen (nearly) edge-on: the ray
 * runs in the face's plane, the edge functions are rounding noise, and the point they give
 * lies on the face but off the ray (its depth and scalar belong elsewhere).  A fuzz-found
 * ray inside an interior face's plane took its scalar from such weights, and a far
 * perspective ray through a thin slab integrated a chord of 11 instead of 1.008.  Every
 * well-conditioned face passes: the residual is ~eps / (its projected shape factor). */
VF_INLINE bool face_weights_ok(vf_pv p0, vf_pv p1, vf_pv p2, real l0, real l1, real l2)
{
    const real S = l0 + l1 + l2;
    /* the common case first, cheaply: a projected area that is no sliver of the face's reach */
    const real r = fmax(fmax(fmax(fabs(p0.x), fabs(p0.y)), fmax(fabs(p1.x), fabs(p1.y))),
                         fmax(fabs(p2.x), fabs(p2.y)));
    if (S > R(0x1p-10) * (r * r)) return true;
    const real rx = l0 * p0.x + l1 * p1.x + l2 * p2.x, ry = l0 * p0.y + l1 * p1.y + l2 * p2.y;
    const real m = fmax(p0.x * p0.x + p0.y * p0.y, fmax(p1.x * p1.x + p1.y * p1.y, p2.x * p2.x + p2.y * p2.y));
    return S > R(0.0) && rx * rx + ry * ry <= R(0x1p-24) * (S * S) * m;
}

/* A tet's four faces in the ray frame (x, y, z = depth; the ray is the z axis), for the rays whose
 * entry or exit face is seen (nearly) edge-on.  The tet's barycentric coordinates along the ray are
 * lambda_j(t) = (alpha_j - t S_j) / V per face opposite j taken inward, with alpha_j = sum z E and
 * S_j = sum E over its edge functions (S_j > 0: back-facing, the ray leaves through that side;
 * < 0: front-facing), V = sum alpha_j (sum S_j = 0); its plane is crossed at t = alpha_j / S_j.
 * Index 0: the entry face A B C (opposite D); 1: A B D, 2: B C D, 3: C A D (walk_step's exits
 * 0, 1, 2).  ok[j]: the face's weights pass face_weights_ok (its root is well-conditioned). */
typedef struct { real S[4], a[4], V; bool ok[4]; } vf_tet_frame;

VF_INLINE void tet_frame(vf_tet_frame *f, vf_pv pa, vf_pv pb, vf_pv pc, vf_pv pd,
                         real eAB, real eBC, real eCA, real eDA, real eDB, real eDC)
{
    /* inward: C B A, then (A B D), (B C D), (C A D) as walk_step orders its exits */
    f->S[0] = -(eAB + eBC + eCA); f->a[0] = -(eBC * pa.z + eCA * pb.z + eAB * pc.z);
    f->S[1] = eDA - eDB + eAB;    f->a[1] = -eDB * pa.z + eDA * pb.z + eAB * pd.z;
    f->S[2] = eDB - eDC + eBC;    f->a[2] = -eDC * pb.z + eDB * pc.z + eBC * pd.z;
    f->S[3] = eDC - eDA + eCA;    f->a[3] = -eDA * pc.z + eDC * pa.z + eCA * pd.z;
    f->V = f->a[0] + f->a[1] + f->a[2] + f->a[3];
    /* each face's weights in the orientation that makes them positive (its S > 0) */
    const real g0 = f->S[0] > R(0.0) ? R(1.0) : -R(1.0), g1 = f->S[1] > R(0.0) ? R(1.0) : -R(1.0);
    const real g2 = f->S[2] > R(0.0) ? R(1.0) : -R(1.0), g3 = f->S[3] > R(0.0) ? R(1.0) : -R(1.0);
    f->ok[0] = face_weights_ok(pc, pb, pa, -g0 * eAB, -g0 * eCA, -g0 * eBC);
    f->ok[1] = face_weights_ok(pa, pb, pd, -g1 * eDB, g1 * eDA, g1 * eAB);
    f->ok[2] = face_weights_ok(pb, pc, pd, -g2 * eDC, g2 * eDB, g2 * eBC);
    f->ok[3] = face_weights_ok(pc, pa, pd, -g3 * eDA, g3 * eDC, g3 * eCA);
}

/* The ray's depths in the tet's closure allowed by its well-conditioned faces other than SKIP
 * (the ill-conditioned one, and the entry face: -1 for none): [max of front-facing roots,
 * min of back-facing roots] (the tet is convex). */
VF_INLINE real2 tet_depth_range(const vf_tet_frame *f, int skip0, int skip1)
{
    real lo = -VF_INF, hi = VF_INF;
    for (int j = 0; j < 4; ++j) {
        if (j == skip0 || j == skip1 || !f->ok[j]) continue;
        const real t = f->a[j] / f->S[j];
        if (f->S[j] > R(0.0)) hi = fmin(hi, t); else lo = fmax(lo, t);
    }
    return (real2)(lo, hi);
}

/* The tet's linear field along the ray, s(t) = s0 + g t (lambda of D is face 0's, of C face 1's,
 * of A face 2's, of B face 3's); false where V is rounding noise (a sliver). */
VF_INLINE bool tet_scalar_line(const vf_tet_frame *f, vf_pv pa, vf_pv pb, vf_pv pc, vf_pv pd, real *s0, real *g)
{
    const real vmag = fabs(f->a[0]) + fabs(f->a[1]) + fabs(f->a[2]) + fabs(f->a[3]);
    if (!(fabs(f->V) > R(0x1p-11) * vmag)) return false;
    *s0 = (pd.s * f->a[0] + pc.s * f->a[1] + pa.s * f->a[2] + pb.s * f->a[3]) / f->V;
    *g = -(pd.s * f->S[0] + pc.s * f->S[1] + pa.s * f->S[2] + pb.s * f->S[3]) / f->V;
    return true;
}

/* S clamped to the tet's vertex values (a linear field never leaves them). */
VF_INLINE real tet_clamp_scalar(real s, vf_pv pa, vf_pv pb, vf_pv pc, vf_pv pd)
{
    return clamp(s, fmin(fmin(pa.s, pb.s), fmin(pc.s, pd.s)), fmax(fmax(pa.s, pb.s), fmax(pc.s, pd.s)));
}

/* The exit when the exit face's weights fail face_weights_ok: the ray runs (within rounding)
 * in that face's plane, so the exact exit depth is ill-posed, but it is bounded by the entry
 * depth and by the tet: the ray is in the tet's closure from t_in up to the
 * first crossing of another back-facing face's plane, a well-conditioned root.  Any depth in
 * that range is a point of the ray on the exit face within rounding, where the two tets'
 * fields agree; the scalar there follows the tet's linear field along the ray (s_in + g dt),
 * not from the face's noisy weights.  `exit`: walk_step's 0, 1, 2. */
VF_COLD void walk_exit_bounded(vf_pv pa, vf_pv pb, vf_pv pc, vf_pv pd,
                               real eAB, real eBC, real eCA, real eDA, real eDB, real eDC,
                               int exit, real t_in, real s_in, real *t_out, real *s_out)
{
    vf_tet_frame f;
    tet_frame(&f, pa, pb, pc, pd, eAB, eBC, eCA, eDA, eDB, eDC);
    real t_hi = tet_depth_range(&f, 0, exit + 1).y;
    if (!(t_hi < VF_INF)) t_hi = fmax(fmax(pa.z, pb.z), fmax(pc.z, pd.z));
    t_hi = fmax(t_hi, t_in);
    /* the exit face's own (noisy) depth, kept where it lies in the admissible range */
    const real Sx = f.S[exit + 1];
    const real t = clamp(Sx > R(0.0) ? f.a[exit + 1] / Sx : t_hi, t_in, t_hi);
    /* continuity with the entry: s_in + (t - t_in) ds/dt (a sliver: s_in, a zero-length step) */
    real s0, g;
    *s_out = tet_scalar_line(&f, pa, pb, pc, pd, &s0, &g)
             ? tet_clamp_scalar(s_in + (t - t_in) * g, pa, pb, pc, pd) : s_in;
    *t_out = t;
}

/* The entry when the entry face (A, B, C) is seen (nearly) edge-on: a ray running in the plane of
 * a boundary face (a lattice viewed along its faces: the sweep in tests/test_extremes.py entered
 * 0.07 early and integrated a chord 5 % long).  As at the exit, the depth is bounded by the tet's
 * other, well-conditioned faces: the ray enters the face's triangle where it crosses the plane of
 * the neighbouring front-facing face. */
VF_COLD void walk_enter_bounded(vf_pv pa, vf_pv pb, vf_pv pc, vf_pv pd, real eAB, real eBC, real eCA,
                                real *t_in, real *s_in)
{
    real eDA, eDB, eDC;
    ray_esign(pd, pa, &eDA); ray_esign(pd, pb, &eDB); ray_esign(pd, pc, &eDC);
    vf_tet_frame f;
    tet_frame(&f, pa, pb, pc, pd, eAB, eBC, eCA, eDA, eDB, eDC);
    const real2 r = tet_depth_range(&f, 0, -1);
    const real lo = r.x > -VF_INF ? r.x : fmin(fmin(pa.z, pb.z), fmin(pc.z, pd.z));
    const real hi = fmax(r.y < VF_INF ? r.y : fmax(fmax(pa.z, pb.z), fmax(pc.z, pd.z)), lo);
    const real t = clamp(*t_in, lo, hi);
    real s0, g;
    if (tet_scalar_line(&f, pa, pb, pc, pd, &s0, &g)) *s_in = tet_clamp_scalar(s0 + g * t, pa, pb, pc, pd);
    *t_in = t;
}

/* One ray's walk through the mesh: where it is (tet T, entry face (A, B, C) with its
 * projected vertices and edge functions, depth and scalar at the entry point) and what it
 * has gathered (acc).  A walk is entered once and stepped until it ends.  (Several walks in
 * flight per work-item, stepped in turn, were slower on PoCL: the lanes' state spilled;
 * docs/results.md, "Kernel notes".) */
typedef struct {
    vf_ray ray;         /* on the world path: depths re-based on the entry point */
    int T;              /* the current tet */
    int A, B, C;        /* entry face, CCW as the ray sees it */
    int D;              /* T's fourth vertex, and its position (loaded ahead: see walk_step) */
    real4 PD;
    vf_pv pa, pb, pc;
    real eAB, eBC, eCA;
    real t_in, s_in;   /* depth and scalar where the ray entered T */
    real tmin;         /* clip depth (perspective: the eye), in the walk's depths */
    real t_entry;      /* depth where the ray entered the mesh: the fragment's compositing order */
#ifdef VF_ISO
    __constant const real4 *iso;   /* the isovalues (vf_iso.h) */
    int n_iso;
#endif
#ifdef VF_SHADE
    real3 sl, sh;      /* the light and half vectors in the ray's frame (vf_shade.h) */
    real4 sk;          /* (ambient, diffuse, specular, power) */
    int sn;            /* the power as an integer, -1 if it is not one */
#endif
#ifdef VF_FAR
    real tfar;         /* the far depth (a surface hit, the clip interval's end) in the walk's depths: the walk ends there */
#endif
    vf_acc acc;
} vf_walk;

/* Enter the mesh through external face b (an index into m->bface), which the caller found
 * covering the ray with the entering (CCW) orientation. */
VF_INLINE void walk_enter(vf_walk *w, const vf_mesh *m, const vf_tf *tf, const vf_ray *ray0, real tmin, int b)
{
    const int4 bf = m->bface[b];
    w->T = bf.w;
    w->A = bf.x; w->B = bf.y; w->C = bf.z;
    w->D = tet_xor(m, w->T) ^ w->A ^ w->B ^ w->C;   /* the new vertex (vf_mesh.h) */
    w->PD = m->points[w->D];
    w->ray = *ray0;
    const real4 PA = m->points[w->A];
    vf_pv pa = ray_project(ray0, PA), pb = ray_project(ray0, m->points[w->B]),
          pc = ray_project(ray0, m->points[w->C]);
    real eAB, eBC, eCA;
    ray_esign(pa, pb, &eAB); ray_esign(pb, pc, &eBC); ray_esign(pc, pa, &eCA);
    real t_in, s_in;
    VF_BARY(pa, pb, pc, eBC, eCA, eAB, t_in, s_in);
    if (!face_weights_ok(pa, pb, pc, eBC, eCA, eAB))
        walk_enter_bounded(pa, pb, pc, ray_project(ray0, w->PD), eAB, eBC, eCA, &t_in, &s_in);
    real4 plane, grad;
    const bool has_plane = !ray0->projected && face_params_sorted(m->points, w->A, w->B, w->C, &plane, &grad);
    if (has_plane) {
        /* Perspective: the entry point from the face's world plane, as at every exit (walk_step
         * says why: a needle's far vertices make the weights' depths ill-conditioned). */
        real t_p, s_p;
        if (face_plane_eval(ray0, plane, grad, pa, PA, &t_p, &s_p) && on_face(pa, pb, pc, t_p, s_p)) {
            t_in = t_p; s_in = s_p;
        }
    }
    w->t_entry = t_in;
    if (!ray0->projected) {
        /* Re-base depths on the entry point: (P - oz).d is then small along the whole segment,
         * so differences of depths (cell lengths) keep float32 precision.  x and y, which make
         * every topological decision, still come from the original origin (bitwise as in scan).
         * oz carries the rounding of a depth measured from the far eye (eps |oz - eye|), along
         * the ray as much as across it: across, it is a ray moved by that much, but along, it
         * would lengthen or shorten the first cell.  So the entry face's plane is evaluated
         * again from oz (its depth there is that rounding).  A face seen face-on spans no depth,
         * so on_face holds a plane's t (a length along d) to the vertices' (P - oz).d (a
         * projection on it) exactly, and a direction a few ulps from unit length parts them:
         * there the weights give the depth, now of depths measured from oz, so their rounding
         * is that of small numbers (and a face-on face's weights multiply no depth extent).
         * Where neither holds (a face seen edge-on) the entry is at depth 0.  (Projected frames
         * measure depth from the origin plane just behind the mesh already.) */
        w->ray.oz = ray0->o + t_in * ray0->d;
        pa = ray_project(&w->ray, PA); pb = ray_project(&w->ray, m->points[w->B]);
        pc = ray_project(&w->ray, m->points[w->C]);
        tmin -= t_in;
        t_in = R(0.0);
        real t_p, s_p;
        if (has_plane && face_plane_eval(&w->ray, plane, grad, pa, PA, &t_p, &s_p) && on_face(pa, pb, pc, t_p, s_p)) {
            t_in = t_p; s_in = s_p;
        } else if (face_weights_ok(pa, pb, pc, eBC, eCA, eAB)) {
            VF_BARY(pa, pb, pc, eBC, eCA, eAB, t_p, s_p);
            t_in = t_p;
        }
    }
    w->pa = pa; w->pb = pb; w->pc = pc;
    w->eAB = eAB; w->eBC = eBC; w->eCA = eCA;
#ifdef VF_CELL_DATA
    s_in = m->cell_s[w->T];   /* cell data: the tet's own value, constant over it */
#endif
    w->t_in = t_in; w->s_in = s_in; w->tmin = tmin;
    w->acc.C = (real3)(R(0.0));
    w->acc.T = R(1.0);
#ifdef VF_AOV
    w->acc.hit = VF_INF;
    w->acc.hit_off = ray0->projected ? R(0.0) : w->t_entry;
#endif
    w->acc.tau = R(0.0);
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
    real eDA, eDB, eDC;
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
    const real lA = e0 ? -eDB : e1 ? -eDC : -eDA;   /* E(Y -> D) */
    const real lB = e0 ? eDA : e1 ? eDB : eDC;      /* E(D -> X) */
    const real lD = e0 ? w->eAB : e1 ? w->eBC : w->eCA;   /* E(X -> Y) */
    /* exit face parameters: depth and scalar where the ray crosses it */
    const int loc = tet_slot(opp, X, Y, D);
    const int n = tet_neighbour(m, T, loc);
    real t_out, s_out;
    /* Depth and scalar where the ray crosses the exit face.  Perspective rays (and every ray
     * with the face-buffer cache) take them from the face's world plane, evaluated from X's
     * frame coordinates or, on world rays, from D relative to the entry point (vf_cache.h,
     * face_plane_eval): their frame coordinates of far vertices carry rounding of eps |P - eye|,
     * which barycentric weights multiply by the face's depth extent (a fuzz-found needle with
     * the eye inside: tests/test_fuzz.py::test_found_needle_eye_inside).  Projected rays'
     * coordinates are relative to the camera axis, so their weights stay well conditioned. */
    bool ok;
#if VF_CACHE_SIZE > 0
    cache_exit(cache, ray, m->points, T, loc, n, X, Y, D, px, w->PD, &t_out, &s_out, &ok);
#else
    ok = !ray->projected && face_plane_exit(ray, m->points, X, Y, D, px, w->PD, &t_out, &s_out);
#endif
    ok = ok && on_face(px, py, pd, t_out, s_out);
    if (!ok) {
        VF_BARY(px, py, pd, lA, lB, lD, t_out, s_out);
        if (!face_weights_ok(px, py, pd, lA, lB, lD))
            walk_exit_bounded(pa, pb, pc, pd, w->eAB, w->eBC, w->eCA, eDA, eDB, eDC, e0 ? 0 : e1 ? 1 : 2,
                              w->t_in, w->s_in, &t_out, &s_out);
    }
    t_out = fmax(t_out, w->t_in);  /* rays are monotone; guards rounding on slivers */
#ifdef VF_FAR
    /* An opaque surface (or the clip interval's end) inside this tet: the segment ends at its hit, where the scalar is the tet's linear
     * field between the segment's ends (exact: linear along the ray in a tet), and so does the walk. */
    const bool at_surface = t_out >= w->tfar;
    if (at_surface) {
        const real f = t_out > w->t_in ? (w->tfar - w->t_in) / (t_out - w->t_in) : R(0.0);
        s_out = w->s_in + f * (s_out - w->s_in);
        t_out = w->tfar;
    }
#endif
    /* The next step's loads (the next tet's XOR, then its new vertex) are issued before this
     * segment's integral, whose arithmetic then runs while they are in flight: one ray's steps
     * are otherwise a chain of load -> decide -> integrate -> load.  On the boundary (n < 0)
     * they read tet 0 and vertex 0, always in range, and are not used. */
    const int D_next = n >= 0 ? (tet_xor(m, max(n, 0)) ^ X ^ Y ^ D) : 0;
    const real4 P_next = m->points[D_next];
#ifdef VF_CELL_DATA
    /* Cell data: the segment's scalar is its tet's, constant (s_in holds it), so the segment is one piece
     * of constant colour and extinction (exact: ea_weights with equal ends); at the face the interval
     * moves to the next tet's value, the next segment's. */
    s_out = w->s_in;
#endif
#ifdef VF_SHADE
    acc->shade = shade_terms(pa, pb, pc, pd, w->sl, w->sh, w->sk, w->sn);   /* the tet's light (vf_shade.h) */
#endif
#ifdef VF_PROFILE_NO_INTEGRATION   /* profiling only (scripts/profile): traversal alone */
    acc->tau += R(1e-6) * (t_out - w->t_in);
#else
#ifdef VF_ISO
    if (iso_crossed(w->iso, w->n_iso, w->s_in, s_out)) {   /* layers at the isovalues crossed (vf_iso.h) */
#ifdef VF_SHADE
        const real2 lit = acc->shade;
#else
        const real2 lit = iso_headlight(pa, pb, pc, pd);
#endif
        iso_integrate(tf, acc, w->iso, w->n_iso, w->t_in, w->s_in, t_out, s_out, w->tmin, lit);
    } else
#endif
    seg_integrate(tf, acc, w->t_in, w->s_in, t_out, s_out, w->tmin);
#endif
#ifdef VF_CELL_DATA
    if (n >= 0) {
        s_out = m->cell_s[n];
        tf_seek(tf, &acc->iv, s_out);
        acc->v = tf_at(&acc->iv, s_out);
    }
#endif
#ifdef VF_FAR
    if (at_surface) return false;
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

/* Enter the walk of a ray from external face b whose depths are limited to [tmin, tfar] (in the ray's
 * original depths: TFAR is the surface the ray hits first, VF_SURFACE, or the end of the clip planes'
 * interval, VF_CLIP); false when nothing of the walk is left before tfar (its fragment is then empty). */
VF_INLINE bool walk_begin(vf_walk *w, const vf_mesh *m, const vf_tf *tf, const vf_ray *ray0, real tmin, real tfar,
                          int b)
{
    walk_enter(w, m, tf, ray0, tmin, b);
#ifdef VF_FAR
    w->tfar = ray0->projected ? tfar : tfar - w->t_entry;   /* perspective walks measure from their entry */
    return w->t_in < w->tfar;   /* else the surface (or the clip) hides this visit: an empty fragment */
#else
    return true;
#endif
}

#endif
