/* Exact isosurfaces (VF_ISO, vfray --iso): where a ray's segment crosses an isovalue V of the tet's linear field.
 *
 * Along a segment the scalar is linear, so it meets V at one computable depth.  A vertex at or above V counts
 * as above (VTK's marching-tets test); a segment starts with the scalar the one before it ended with (the walk
 * carries it), so a ray through a vertex, edge or face whose value is exactly V crosses it once, never twice or
 * not at all.  Interpolated at a vertex of value V, a scalar comes out within rounding of V, on either side
 * (a perspective ray through a lattice vertex crossed three times): so "above" is s >= V - tol, tol a few
 * float32 roundings of the field's magnitude (the table's third number), and every value within rounding of
 * V counts as V.  Each crossing is a layer of opacity O and colour c (premultiplied O c, optical depth -log(1-O),
 * so an opaque one ends the ray), composited between the volume in front of it and the volume behind it, both
 * integrated exactly.  Its light: the tet's gradient as normal, the volume's model under VF_SHADE (A c + B,
 * vf_shade.h), else the surfaces' headlight (0.25 + 0.75 |n.d|, vf_surface.cl).
 *
 * The table: per isovalue two real4, (V, O, tol, 0) and (r, g, b, 0), at most VF_ISO_MAX of them. */
#ifndef VF_ISO_H
#define VF_ISO_H
#pragma OPENCL FP_CONTRACT OFF
#include "vf_integrate.h"
#include "vf_shade.h"

#define VF_ISO_MAX 8

/* (A, B) of a layer's light without VF_SHADE: the surfaces' headlight, 0.25 + 0.75 |n.d| with the tet's gradient
 * as normal (d is the frame's z), unlit (1) where the tet has no gradient */
VF_INLINE real2 iso_headlight(vf_pv pa, vf_pv pb, vf_pv pc, vf_pv pd)
{
    real gx, gy, gz, det;
    VF_SHADE_GRAD(real, pa.x, pa.y, pa.z, pa.s, pb.x, pb.y, pb.z, pb.s, pc.x, pc.y, pc.z, pc.s,
                  pd.x, pd.y, pd.z, pd.s, gx, gy, gz, det)
    const real gg = gx * gx + gy * gy + gz * gz;
    if (!(gg > R(0.0) && gg < VF_INF) || det == R(0.0)) return (real2)(R(1.0), R(0.0));
    return (real2)(R(0.25) + R(0.75) * (fabs(gz) / sqrt(gg)), R(0.0));
}

/* Whether the segment from scalar S0 to S1 crosses any of the N isovalues of ISO */
VF_INLINE bool iso_crossed(__constant const real4 *iso, int n, real s0, real s1)
{
    bool any_ = false;
    for (int i = 0; i < n; ++i) {
        const real V = iso[2 * i].x - iso[2 * i].z;   /* above: s >= V - tol */
        any_ |= (s0 >= V) != (s1 >= V);
    }
    return any_;
}

/* seg_integrate with the isovalues of ISO crossed on the way composited in depth order; LIGHT = (A, B) of the
 * tet's lit colour for a layer (vf_shade.h: the model under VF_SHADE, else the headlight's A, B = 0) */
VF_COLD void iso_integrate(const vf_tf *tf, vf_acc *a, __constant const real4 *iso, int n, real t0, real s0, real t1,
                           real s1, real tmin, real2 light)
{
    bool done[VF_ISO_MAX];
    for (int i = 0; i < VF_ISO_MAX; ++i) done[i] = i >= n;
    for (;;) {
        /* the nearest crossing still ahead (the isovalues a segment crosses are met in order of depth) */
        int best = -1;
        real tb = t1;
        for (int i = 0; i < n; ++i) {
            const real V = iso[2 * i].x, Vt = V - iso[2 * i].z;
            if (done[i] || (s0 >= Vt) == (s1 >= Vt)) continue;
            const real tc = s1 != s0 ? clamp(t0 + (t1 - t0) * ((V - s0) / (s1 - s0)), t0, t1) : t0;
            if (best < 0 || tc < tb) { best = i; tb = tc; }
        }
        if (best < 0) break;
        done[best] = true;
        const real V = iso[2 * best].x;
        seg_integrate(tf, a, t0, s0, tb, V, tmin);
        if (tb >= tmin) {   /* a layer in front of the clip depth (or the eye) only */
            const real O = iso[2 * best].y;
            const real3 c = iso[2 * best + 1].xyz;
            a->C += a->T * (O * (light.x * c + light.y));
            a->T *= R(1.0) - O;
            a->tau += O < R(1.0) ? -log1p(-O) : VF_INF;
#ifdef VF_AOV
            if (O >= R(1.0) && !(a->hit < VF_INF)) a->hit = tb + a->hit_off;   /* the first opaque hit */
#endif
        }
        if (a->tau >= VF_TAU_STOP) return;
        t0 = tb; s0 = V;
    }
    seg_integrate(tf, a, t0, s0, t1, s1, tmin);
}

#endif
