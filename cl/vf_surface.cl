/* Opaque surfaces in the volume (vfray --surface, --walls): each pixel's first hit, the depth where
 * its rays stop (VF_SURFACE in vf_frame.h and vf_tet.h) and the colour composited behind them.
 *
 * Three passes over the band, all 32-bit atomics (no 64-bit atomics needed on any device):
 *   surface_hits   one work-item per triangle, pick 0: every pixel of its box that its triangle covers keeps
 *                  the nearest hit's float32 depth as an order-preserving key (surf_key);
 *   surface_hits   again, pick 1: where its hit has the pixel's nearest key, the lowest triangle id
 *                  (deterministic whatever the scheduling);
 *   surface_shade  one work-item per pixel: the chosen triangle's hit depth in the kernels' reals and its
 *                  headlight shading.
 * Coverage is the traversal's own exact edge test (ray_esign, vf_camera.h), in either winding, so a ray
 * through a shared edge hits one of the two triangles: no cracks. */
#pragma OPENCL FP_CONTRACT OFF
#include "vf_frame.h"

/* A float's bits as a uint whose unsigned order is the float's order (negative depths too: orthographic
 * frames measure from a plane just before the mesh, and a surface may lie in front of it). */
VF_INLINE uint surf_key(real t)
{
    const uint u = as_uint((float)t);
    return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}

/* VF_CLIP: a surface is hit only where the clip planes keep it, the depths clip_interval (vf_frame.h) gives
 * the ray's volume too, from the planes as the trace kernels take them. */
#ifdef VF_CLIP
#define VF_SURF_CLIP_ARGS , __constant const real4 *clip, int n_clip
#define VF_SURF_CLIP_PASS , clip, n_clip
#define VF_SURF_CLIP_PARAM , __constant const real4 *clip, int n_clip
#else
#define VF_SURF_CLIP_ARGS
#define VF_SURF_CLIP_PASS
#define VF_SURF_CLIP_PARAM
#endif

/* The hit of the ray with triangle (A, B, C) (ray-frame vertices: projected for orthographic frames,
 * world for perspective ones): true and its depth where the ray crosses it in front of TMIN (and, with
 * VF_CLIP, where the clip planes keep it). */
VF_INLINE bool surf_hit(const vf_ray *ray, real4 A, real4 B, real4 C, real tmin, real *t VF_SURF_CLIP_PARAM)
{
    const vf_pv pa = ray_project(ray, A), pb = ray_project(ray, B), pc = ray_project(ray, C);
    real eAB, eBC, eCA;
    const int sAB = ray_esign(pa, pb, &eAB), sBC = ray_esign(pb, pc, &eBC), sCA = ray_esign(pc, pa, &eCA);
    if (!((sAB == 1 && sBC == 1 && sCA == 1) || (sAB == -1 && sBC == -1 && sCA == -1))) return false;
    real s;
    VF_BARY(pa, pb, pc, eBC, eCA, eAB, *t, s);
#ifdef VF_CLIP
    const real2 kept = clip_interval(clip, n_clip, ray, (real2)(-VF_INF, VF_INF));
    if (!(*t >= kept.x && *t <= kept.y)) return false;
#endif
    return *t > tmin;
}

/* The box of pixels (i0, j0, i1, j1), exclusive ends, clipped to the band, that triangle tri may cover;
 * a triangle reaching behind a perspective eye takes the whole band. */
VF_INLINE int4 surf_box(__constant const vf_camera *cam, __global const real4 *world, int4 tri)
{
    real z0, z1, z2;
    const real2 a = cam_pixel(cam, world[tri.x].xyz, &z0), b = cam_pixel(cam, world[tri.y].xyz, &z1),
                c = cam_pixel(cam, world[tri.z].xyz, &z2);
    const int W = cam->size.x, H = cam->size.y;
    if (cam_is_perspective(cam) && !(z0 > R(0.0) && z1 > R(0.0) && z2 > R(0.0))) return (int4)(0, 0, W, H);
    const real x0 = fmin(fmin(a.x, b.x), c.x), x1 = fmax(fmax(a.x, b.x), c.x);
    const real y0 = fmin(fmin(a.y, b.y), c.y), y1 = fmax(fmax(a.y, b.y), c.y);
    /* pixel centres at integers: one pixel of slack against the box's rounding (the test decides) */
    return (int4)(clamp((int)floor(x0) - 1, 0, W), clamp((int)floor(y0) - 1, 0, H),
                  clamp((int)ceil(x1) + 2, 0, W), clamp((int)ceil(y1) + 2, 0, H));
}

/* Per triangle, two passes over the pixels of its box that it covers.  PICK 0: the nearest hit's depth key
 * per pixel (atomic_min; depth_bits starts at 0xFFFFFFFF).  PICK 1: where its hit has the pixel's nearest
 * key, the lowest such triangle id (atomic_min: deterministic whatever the scheduling). */
__kernel void surface_hits(__constant const vf_camera *cam, __global const real4 *world,
                           __global const real4 *verts, __global const int4 *tris, int ntri, int pick,
                           __global uint *depth_bits, __global int *tri_id VF_SURF_CLIP_ARGS)
{
    const int k = get_global_id(0);
    if (k >= ntri) return;
    const int4 tri = tris[k];
    const int4 box = surf_box(cam, world, tri);
    const real4 A = verts[tri.x], B = verts[tri.y], C = verts[tri.z];
    const int W = cam->size.x;
    for (int j = box.y; j < box.w; ++j)
        for (int i = box.x; i < box.z; ++i) {
            const int p = j * W + i;
            const vf_ray ray = cam_ray(cam, i, j);
            real t;
            if (!surf_hit(&ray, A, B, C, cam->scale.z, &t VF_SURF_CLIP_PASS)) continue;
            if (!pick) atomic_min(&depth_bits[p], surf_key(t));
            else if (surf_key(t) == depth_bits[p]) atomic_min(&tri_id[p], k);
        }
}

/* Per pixel: the chosen triangle's depth (the rays' far end, +inf without a hit) and its colour, lit by a
 * headlight: COLOR (ambient 0.25 + diffuse 0.75 |n . d|), either side of the surface alike; under VF_SHADE by
 * the volume's model and light (vf_shade.h: A c + B, the triangle's normal, shade_k/shade_n/shade_light as
 * the trace kernels take them). */
#ifdef VF_SHADE
#define VF_SURF_SHADE_ARGS , real4 shade_k, int shade_n, real4 shade_light, __global const real4 *vnormals, int smooth
#else
#define VF_SURF_SHADE_ARGS
#endif
__kernel void surface_shade(__constant const vf_camera *cam, __global const real4 *world,
                            __global const real4 *verts, __global const int4 *tris, int npix,
                            __global const int *tri_id, real4 color, __global real *surf_t,
                            __global real4 *surf_c VF_SURF_SHADE_ARGS VF_SURF_CLIP_ARGS)
{
    const int p = get_global_id(0);
    if (p >= npix) return;
    const int k = tri_id[p];
    surf_t[p] = VF_INF;
    surf_c[p] = (real4)(R(0.0));
    if (k == INT_MAX) return;
    const int W = cam->size.x;
    const vf_ray ray = cam_ray(cam, p % W, p / W);
    const int4 tri = tris[k];
    real t;
    if (!surf_hit(&ray, verts[tri.x], verts[tri.y], verts[tri.z], cam->scale.z, &t VF_SURF_CLIP_PASS)) return;
    real3 n = normalize(cross(world[tri.y].xyz - world[tri.x].xyz, world[tri.z].xyz - world[tri.x].xyz));
#ifdef VF_SHADE
    if (smooth) {   /* the vertices' own normals, weighted by the hit's barycentric coordinates (surf_hit's) */
        const vf_pv pa = ray_project(&ray, verts[tri.x]), pb = ray_project(&ray, verts[tri.y]),
                    pc = ray_project(&ray, verts[tri.z]);
        real eAB, eBC, eCA;
        ray_esign(pa, pb, &eAB); ray_esign(pb, pc, &eBC); ray_esign(pc, pa, &eCA);
        const real S = eAB + eBC + eCA;
        const real3 m = S != R(0.0)
            ? (eBC * vnormals[tri.x].xyz + eCA * vnormals[tri.y].xyz + eAB * vnormals[tri.z].xyz) / S
            : vnormals[tri.x].xyz;
        if (cam_dot(m, m) > R(0.0)) n = normalize(m);
    }
    const real3 v = -ray.d, l = shade_light.w != R(0.0) ? -shade_light.xyz : v;   /* toward the eye, the light */
    const real3 hv = l + v;
    const real hn = sqrt(cam_dot(hv, hv));
    const real nh = hn > R(0.0) ? fabs(cam_dot(n, hv)) / hn : R(0.0);
    real sp;
    if (shade_n >= 0) {
        VF_SHADE_POWN(real, nh, shade_n, sp)
    } else {
        sp = pow(nh, shade_k.w);
    }
    surf_t[p] = t;
    surf_c[p] = (real4)(color.xyz * (shade_k.x + shade_k.y * fabs(cam_dot(n, l))) + shade_k.z * sp, R(1.0));
#else
    const real lit = R(0.25) + R(0.75) * fabs(cam_dot(n, ray.d));
    surf_t[p] = t;
    surf_c[p] = (real4)(color.xyz * lit, R(1.0));
#endif
}
