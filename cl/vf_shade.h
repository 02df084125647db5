/* Shaded volumes (VF_SHADE, vfray --shade): vtkVolumeProperty's model, exact within the integral.
 *
 * Within a tet the scalar is linear, so its gradient g is constant and so is the unit normal n = g / |g|: a
 * directional light's diffuse and specular terms are constants per tet, and the lit colour
 * A c(s) + B (A = ambient + diffuse |n.l|, B = specular |n.h|^power, white highlights; two-sided, as VTK's
 * default two-sided lighting) stays linear in s along the chord.  The segment's integral then stays exact:
 * A scales the unlit colour weights and B takes the opacity weights (acc_piece, vf_integrate.h).  A tet with no
 * gradient (a constant field, or a flat one) is unshaded: A = 1, B = 0.
 *
 * Everything is computed in the ray's frame (x, y across the ray, z along it: vf_camera.h), where the walk
 * holds the tet's vertices: l and h are the light and half vectors there (frag_enter sets them per ray).  The
 * same macro text serves the scalar walk and the packets (vf_packet.h), so both compute the same operations
 * in the same order: integer powers (VTK's default 10) by squaring in a loop the same for every lane, others
 * through pow lane by lane. */
#ifndef VF_SHADE_H
#define VF_SHADE_H
#pragma OPENCL FP_CONTRACT OFF
#include "vf_camera.h"
#include "vf_inline.h"
#include "vf_real.h"

/* The gradient of the field over the tet (a, b, c, d: x, y, z, s each) times its determinant DET, and DET:
 * g det = d1 (e2 x e3) + d2 (e3 x e1) + d3 (e1 x e2), e_i the edges from a, d_i the scalar's differences. */
#define VF_SHADE_GRAD(T, ax, ay, az, as, bx, by, bz, bs, cx, cy, cz, cs, dx, dy, dz, ds, gx, gy, gz, det)  \
    {                                                                                                   \
        const T e1x_ = (bx) - (ax), e1y_ = (by) - (ay), e1z_ = (bz) - (az), d1_ = (bs) - (as);          \
        const T e2x_ = (cx) - (ax), e2y_ = (cy) - (ay), e2z_ = (cz) - (az), d2_ = (cs) - (as);          \
        const T e3x_ = (dx) - (ax), e3y_ = (dy) - (ay), e3z_ = (dz) - (az), d3_ = (ds) - (as);          \
        const T ax_ = e2y_ * e3z_ - e2z_ * e3y_, ay_ = e2z_ * e3x_ - e2x_ * e3z_, az_ = e2x_ * e3y_ - e2y_ * e3x_; \
        const T bx_ = e3y_ * e1z_ - e3z_ * e1y_, by_ = e3z_ * e1x_ - e3x_ * e1z_, bz_ = e3x_ * e1y_ - e3y_ * e1x_; \
        const T cx_ = e1y_ * e2z_ - e1z_ * e2y_, cy_ = e1z_ * e2x_ - e1x_ * e2z_, cz_ = e1x_ * e2y_ - e1y_ * e2x_; \
        det = e1x_ * ax_ + e1y_ * ay_ + e1z_ * az_;                                                      \
        gx = d1_ * ax_ + d2_ * bx_ + d3_ * cx_;                                                          \
        gy = d1_ * ay_ + d2_ * by_ + d3_ * cy_;                                                          \
        gz = d1_ * az_ + d2_ * bz_ + d3_ * cz_;                                                          \
    }

/* |n.l| and |n.h| from g det (the sign of det drops out: two-sided) */
#define VF_SHADE_DOTS(gx, gy, gz, lx, ly, lz, hx, hy, hz, r, nl, nh)            \
    {                                                                           \
        nl = fabs(gx * (lx) + gy * (ly) + gz * (lz)) / r;                       \
        nh = fabs(gx * (hx) + gy * (hy) + gz * (hz)) / r;                       \
    }

/* X to the integer power N >= 0 by squaring: the same multiplications for a scalar and a vector */
#define VF_SHADE_POWN(T, x, n, out)                                             \
    {                                                                           \
        T b_ = (x);                                                             \
        out = (T)(R(1.0));                                                      \
        for (int e_ = (n); e_ > 0; e_ >>= 1) {                                  \
            if (e_ & 1) out = out * b_;                                         \
            b_ = b_ * b_;                                                       \
        }                                                                       \
    }

/* (A, B) of a tet whose vertices in the ray frame are PA, PB, PC, PD, for light and half vectors L and H
 * (the ray frame) and K = (ambient, diffuse, specular, power), N the power as an integer (-1: not one) */
VF_INLINE real2 shade_terms(vf_pv pa, vf_pv pb, vf_pv pc, vf_pv pd, real3 l, real3 h, real4 k, int n)
{
    real gx, gy, gz, det;
    VF_SHADE_GRAD(real, pa.x, pa.y, pa.z, pa.s, pb.x, pb.y, pb.z, pb.s, pc.x, pc.y, pc.z, pc.s,
                  pd.x, pd.y, pd.z, pd.s, gx, gy, gz, det)
    const real gg = gx * gx + gy * gy + gz * gz;
    if (!(gg > R(0.0) && gg < VF_INF) || det == R(0.0)) return (real2)(R(1.0), R(0.0));
    const real r = sqrt(gg);
    real nl, nh, sp;
    VF_SHADE_DOTS(gx, gy, gz, l.x, l.y, l.z, h.x, h.y, h.z, r, nl, nh)
    if (n >= 0) {
        VF_SHADE_POWN(real, nh, n, sp)
    } else {
        sp = pow(nh, k.w);
    }
    return (real2)(k.x + k.y * nl, k.z * sp);
}

/* The light and half vectors of RAY in its frame (x, y, z: vf_camera.h's u, v, d): LIGHT = (the direction
 * the light travels, 1) for a directional light, (0, 0, 0, 0) for the headlight (l = -d); the eye is at -d. */
VF_INLINE void shade_vectors(const vf_ray *ray, real4 light, real3 *l, real3 *h)
{
    real3 t = (real3)(R(0.0), R(0.0), -R(1.0));
    if (light.w != R(0.0)) {
        const real3 L = -light.xyz;
        t = (real3)(cam_dot(L, ray->u), cam_dot(L, ray->v), cam_dot(L, ray->d));
    }
    const real3 v = t + (real3)(R(0.0), R(0.0), -R(1.0));
    const real vn = sqrt(cam_dot(v, v));
    *l = t;
    *h = vn > R(0.0) ? v / vn : (real3)(R(0.0));
}

#endif
