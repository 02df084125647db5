/* Camera rays and the ray-local projection every watertight decision is made in.
 *
 * Watertightness (seed §4, FindNextFace) rests on one rule: every decision about an
 * edge is computed from bitwise identical inputs in every tet that shares it.  Each vertex
 * is put in a ray-local 2-D frame (the ray is the origin) with a fixed operation order;
 * FP_CONTRACT is off so no call site fuses differently.
 *
 * Orthographic frames (vf_ray.projected): every ray shares the camera's frame, so
 * project_vertices (vf_render.cl) projects each vertex once per frame, and a vertex's
 * ray-local coordinates are two subtractions, (X - x_ray, Y - y_ray), from values every
 * tet reads bitwise alike.  Perspective frames project per ray (rays fan out).  A runtime
 * flag, not a build parameter: one program serves both (half the builds). */
#ifndef VF_CAMERA_H
#define VF_CAMERA_H
#pragma OPENCL FP_CONTRACT OFF
#include "vf_inline.h"
#include "vf_real.h"

/* Mirrors vfray.camera.CAMERA_DTYPE (a test checks the layout on the device). */
typedef struct {
    real4 origin;   /* ortho: eye moved back behind the mesh; perspective: the eye */
    real4 right;    /* r = normalize(f x up) */
    real4 up;       /* u = r x f */
    real4 forward;  /* f = normalize(center - eye) */
    real4 scale;    /* (sx, sy, tmin, perspective ? 1 : 0): image half-extents, clip */
    int4 size;       /* (W, rows, row0, H): the frame is W x H; this launch renders the band of
                        rows row0 .. row0 + rows (image blocks, vfray.blocks), indexed from 0 */
} vf_camera;

typedef struct {
    /* projected (orthographic frames): the ray's (x, y) in the camera frame; it runs along
     * the frame's z, and the vertices the kernels read are projected (cam_project) */
    int projected;
    real2 p;
    /* world (perspective frames): */
    real3 o, d;     /* origin and unit direction: t is world length along the ray */
    real3 u, v;     /* ray-local frame; (u, v, -d) is right-handed so CCW = front-facing */
    real3 oz;       /* where depths are measured from (the entry point once traversal
                        starts): cell lengths stay precise however far the eye is */
} vf_ray;

typedef struct { real x, y, z, s; } vf_pv;  /* projected vertex: frame x, y, depth t, scalar */

VF_INLINE real cam_dot(real3 a, real3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

/* a x b with the operations written out: the packet walk (vf_packet.h) computes the same products lane by
 * lane, bitwise, which a runtime's own cross() need not match */
VF_INLINE real3 cam_cross(real3 a, real3 b)
{
    return (real3)(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

/* The one test for the projection: perspective rays fan out from the eye, orthographic ones
 * are parallel (scale.w, set by vfray.camera). */
VF_INLINE bool cam_is_perspective(__constant const vf_camera *cam) { return cam->scale.w != R(0.0); }

/* Pixel (i, j) of the band sampled at its centre: x = 2(i+.5)/W - 1, y = 1 - 2(j+row0+.5)/H, row 0
 * on top.  The frame row and height enter the same integer expression whatever the band, so a
 * pixel's ray is bitwise the same in every banding (and in one launch: row0 = 0, rows = H). */
VF_INLINE vf_ray cam_ray(__constant const vf_camera *cam, int i, int j)
{
    const real x = (real)(2 * i + 1) / (real)cam->size.x - R(1.0);
    const real y = R(1.0) - (real)(2 * (j + cam->size.z) + 1) / (real)cam->size.w;
    const real3 r = cam->right.xyz, u = cam->up.xyz, f = cam->forward.xyz;
    const real xs = x * cam->scale.x, ys = y * cam->scale.y;
    vf_ray ray;
    ray.projected = !cam_is_perspective(cam);
    ray.p = (real2)(xs, ys);
    if (ray.projected) {
        /* orthographic: parallel rays, the camera frame is the ray frame (the traversal reads only
         * p; the world ray is kept for the per-ray paths and the tests) */
        ray.o = cam->origin.xyz + xs * r + ys * u;
        ray.d = f;
        ray.u = r;
        ray.v = u;
    } else {
        ray.o = cam->origin.xyz;
        ray.d = normalize(f + xs * r + ys * u);
        /* Gram-Schmidt r against d: never degenerate for a field of view < 180 deg */
        const real3 uu = normalize(r - cam_dot(r, ray.d) * ray.d);
        ray.u = uu;
        ray.v = cross(uu, ray.d);
    }
    ray.oz = ray.o;
    return ray;
}

/* Image-plane pixel coordinate of a point (continuous, pixel centres at integers; rows counted
 * from the band's first), the inverse of cam_ray's mapping; *zview gets its view depth.  Only
 * for bounding boxes, never for coverage (vfray.camera has the same mapping for tile grouping). */
VF_INLINE real2 cam_pixel(__constant const vf_camera *cam, real3 P, real *zview)
{
    const real3 q = P - cam->origin.xyz;
    real X = cam_dot(q, cam->right.xyz), Y = cam_dot(q, cam->up.xyz);
    const real Z = cam_dot(q, cam->forward.xyz);
    *zview = Z;
    if (cam_is_perspective(cam)) { X /= Z; Y /= Z; }
    const real W = (real)cam->size.x, H = (real)cam->size.w;
    return (real2)((X / cam->scale.x + R(1.0)) * R(0.5) * W - R(0.5),
                    (R(1.0) - Y / cam->scale.y) * R(0.5) * H - R(0.5) - (real)cam->size.z);
}

/* The camera frame of a world point, relative to the orthographic origin plane: (X, Y, depth, s),
 * what project_vertices stores per vertex. */
VF_INLINE real4 cam_project(__constant const vf_camera *cam, real4 P)
{
    const real3 q = P.xyz - cam->origin.xyz;
    return (real4)(cam_dot(q, cam->right.xyz), cam_dot(q, cam->up.xyz), cam_dot(q, cam->forward.xyz), P.w);
}

/* The vertex P in the ray's frame: projected rays read projected vertices (cam_project) and
 * subtract; world rays project per ray.  The branch goes the same way for every ray of a frame. */
VF_INLINE vf_pv ray_project(const vf_ray *ray, real4 P)
{
    vf_pv pv;
    if (ray->projected) {
        pv.x = P.x - ray->p.x;
        pv.y = P.y - ray->p.y;
        pv.z = P.z;
    } else {
        const real3 q = P.xyz - ray->o;
        pv.x = cam_dot(q, ray->u);
        pv.y = cam_dot(q, ray->v);
        pv.z = cam_dot(P.xyz - ray->oz, ray->d);  /* x, y above decide topology; z only measures */
    }
    pv.s = P.w;
    return pv;
}

/* a vector's components along the ray frame (u, v, d): a projected ray's are the frame's axes */
VF_INLINE real ray_du(const vf_ray *ray, real3 a) { return ray->projected ? a.x : cam_dot(a, ray->u); }
VF_INLINE real ray_dv(const vf_ray *ray, real3 a) { return ray->projected ? a.y : cam_dot(a, ray->v); }
VF_INLINE real ray_dd(const vf_ray *ray, real3 a) { return ray->projected ? a.z : cam_dot(a, ray->d); }

/* Exact sign of the perturbed edge function E(a->b) = (a - p) x (b - p), p = the ray
 * at (eps, eps^2) in the frame (symbolic perturbation, so no ray lies on an edge line).
 * a.x*b.y - a.y*b.x is signed exactly: rounding is monotonic, so p != q decides, and
 * when the rounded products tie, fma gives their exact rounding errors.  The result is
 * exactly antisymmetric, so edge orientation needs no canonical order.  *e gets the
 * real value (its sign is right or it is 0), used only as a barycentric weight. */
VF_INLINE int ray_esign(vf_pv a, vf_pv b, real *e)
{
    const real p = a.x * b.y, q = a.y * b.x;
    *e = p - q;
    if (p != q) return p > q ? 1 : -1;
    const real ep = fma(a.x, b.y, -p), eq = fma(a.y, b.x, -q);
    if (ep != eq) return ep > eq ? 1 : -1;
    /* E0 == 0 exactly: E = E0 + eps (a.y - b.y) + eps^2 (b.x - a.x) */
    if (a.y != b.y) return a.y > b.y ? 1 : -1;
    if (a.x != b.x) return b.x > a.x ? 1 : -1;
    return 0; /* edge parallel to the ray: its faces are never crossed */
}

/* Does the ray enter through the face with world vertices (outward order) A, B, C?  The
 * scan conversion's exact coverage test (seed §4): all three edges CCW as the ray sees them. */
VF_INLINE bool ray_enters_face(const vf_ray *ray, real4 A, real4 B, real4 C)
{
    const vf_pv pa = ray_project(ray, A), pb = ray_project(ray, B), pc = ray_project(ray, C);
    real e;
    return ray_esign(pa, pb, &e) == 1 && ray_esign(pb, pc, &e) == 1 && ray_esign(pc, pa, &e) == 1;
}

#endif
