/* Per-frame stages shared by every scheduler (seed §5.1 kernels 1 and 2, the scan
 * conversion, the ray-list distribution and the final compositing). */
#pragma OPENCL FP_CONTRACT OFF
#include "vf_frame.h"

/* Orthographic frames (vf_ray.projected): every vertex in the camera frame once per frame
 * (vf_camera.h).  One work-item per vertex; proj[i] = cam_project(points[i]). */
__kernel void project_vertices(__constant const vf_camera *cam, __global const real4 *points, int n,
                               __global real4 *proj)
{
    const int i = get_global_id(0);
    if (i < n) proj[i] = cam_project(cam, points[i]);
}

/* Kernel 1: visible faces.  NDRange: one work-item per external face (any group size).
 * Reads the world points and the external-face table; appends the indices of the
 * front-facing ones (and those too close to edge-on to call, or straddling the eye plane)
 * to `visible`.  The exact per-ray test in scan and trace decides; this is only a
 * conservative cull. */
__kernel void visible_faces(__constant const vf_camera *cam, __global const real4 *points,
                            __global const int4 *bface, int nb, __global int *visible, __global int *nvis)
{
    const int gid = get_global_id(0);
    if (gid >= nb) return;
    vf_mesh m; m.points = points; m.bface = bface;
    real4 A, B, C;
    mesh_face_points(&m, gid, &A, &B, &C);
    const real3 n = cross(B.xyz - A.xyz, C.xyz - A.xyz);
    const real3 f = cam->forward.xyz;
    bool keep;
    if (!cam_is_perspective(cam)) {
        keep = cam_dot(n, f) <= R(1e-5) * length(n);
    } else {
        const real3 e = cam->origin.xyz;
        const real za = cam_dot(A.xyz - e, f), zb = cam_dot(B.xyz - e, f), zc = cam_dot(C.xyz - e, f);
        const real3 q = A.xyz - e;
        keep = !(za > R(0.0) && zb > R(0.0) && zc > R(0.0)) || cam_dot(n, q) <= R(1e-5) * length(n) * length(q);
    }
    if (keep) visible[atomic_inc(nvis)] = gid;
}

/* Kernel 2: bounding boxes.  One work-item per visible face.  Writes the pixel box
 * (i0, j0, i1, j1), exclusive ends, one pixel of margin: conservative, the exact
 * coverage test follows. */
__kernel void face_bbox(__constant const vf_camera *cam, __global const real4 *points,
                        __global const int4 *bface, __global const int *visible, int nv,
                        __global int4 *bbox)
{
    const int v = get_global_id(0);
    if (v >= nv) return;
    vf_mesh m; m.points = points; m.bface = bface;
    real4 A, B, C;
    mesh_face_points(&m, visible[v], &A, &B, &C);
    real za, zb, zc;
    const real2 a = cam_pixel(cam, A.xyz, &za), b = cam_pixel(cam, B.xyz, &zb), c = cam_pixel(cam, C.xyz, &zc);
    const int W = cam->size.x, H = cam->size.y;
    int4 box = (int4)(0, 0, W, H);
    const bool persp = cam_is_perspective(cam);
    const bool whole = persp && !((za > R(0.0) && zb > R(0.0) && zc > R(0.0)) || (za < R(0.0) && zb < R(0.0) && zc < R(0.0)));
    if (!whole) {
        const real lo_x = fmin(a.x, fmin(b.x, c.x)), hi_x = fmax(a.x, fmax(b.x, c.x));
        const real lo_y = fmin(a.y, fmin(b.y, c.y)), hi_y = fmax(a.y, fmax(b.y, c.y));
        if (isfinite(lo_x) && isfinite(hi_x) && isfinite(lo_y) && isfinite(hi_y)) {
            box.x = (int)clamp(floor(lo_x) - R(1.0), R(0.0), (real)W);
            box.y = (int)clamp(floor(lo_y) - R(1.0), R(0.0), (real)H);
            box.z = (int)clamp(ceil(hi_x) + R(2.0), R(0.0), (real)W);
            box.w = (int)clamp(ceil(hi_y) + R(2.0), R(0.0), (real)H);
        }
    }
    bbox[v] = box;
}

/* Scan conversion.  One work-item per visible face; sweeps its box with the exact entry
 * test.  Count pass (emit == 0): per pixel, the visible faces whose ray enters there
 * (pix_count, atomics) and per face its visible-set size (face_count).  Emit pass
 * (emit != 0, the ray-list distribution): the visible set of face v as (v, pixel) pairs
 * at face_off[v].  One sweep for both, so the two passes see exactly the same pixels. */
__kernel void scan_faces(__constant const vf_camera *cam, __global const real4 *points,
                         __global const int4 *bface, __global const int *visible, __global const int4 *bbox,
                         int nv, int emit, __global int *pix_count, __global int *face_count,
                         __global const int *face_off, __global int2 *pairs)
{
    const int v = get_global_id(0);
    if (v >= nv) return;
    vf_mesh m; m.points = points; m.bface = bface;
    real4 A, B, C;
    mesh_face_points(&m, visible[v], &A, &B, &C);
    const int4 box = bbox[v];
    const int W = cam->size.x;
    int k = emit ? face_off[v] : 0;
    for (int j = box.y; j < box.w; ++j)
        for (int i = box.x; i < box.z; ++i) {
            const vf_ray ray = cam_ray(cam, i, j);
            if (!ray_enters_face(&ray, A, B, C)) continue;
            if (emit) pairs[k] = (int2)(v, j * W + i);
            else atomic_inc(&pix_count[j * W + i]);
            ++k;
        }
    if (!emit) face_count[v] = k;
}

/* Fragment offsets: the exclusive prefix sum of pix_count, on the device so that no frame
 * costs per-pixel host work.  Three launches over chunks of `chunk` consecutive pixels:
 * offsets_chunks sums each chunk (and counts its rays and its deepest pixel), offsets_totals
 * (one work-item) scans the chunk sums in 64 bits, offsets_write scans within each chunk.
 * totals = (fragments, pixels with a ray, max fragments of a pixel, 0); a sum past 2^31 - 1
 * leaves pix_off unusable, which the host checks on totals[0] before it uses them. */
__kernel void offsets_chunks(int npix, int chunk, __global const int *pix_count, __global int4 *chunk_sum)
{
    const int c = get_global_id(0);
    const long p0 = (long)c * chunk;
    if (p0 >= npix) return;
    const int p1 = (int)min((long)npix, p0 + chunk);
    int sum = 0, rays = 0, deepest = 0;
    for (int p = (int)p0; p < p1; ++p) {
        const int n = pix_count[p];
        sum += n; rays += n > 0; deepest = max(deepest, n);
    }
    chunk_sum[c] = (int4)(sum, rays, deepest, 0);
}

__kernel void offsets_totals(int nchunks, __global const int4 *chunk_sum, __global int *chunk_off,
                             __global long *totals)
{
    if (get_global_id(0) != 0) return;
    long off = 0, rays = 0;
    int deepest = 0;
    for (int c = 0; c < nchunks; ++c) {
        const int4 e = chunk_sum[c];
        chunk_off[c] = (int)min(off, (long)INT_MAX);
        off += e.x; rays += e.y; deepest = max(deepest, e.z);
    }
    totals[0] = off; totals[1] = rays; totals[2] = deepest; totals[3] = 0;
}

__kernel void offsets_write(int npix, int chunk, __global const int *pix_count, __global const int *chunk_off,
                            __global int *pix_off)
{
    const int c = get_global_id(0);
    const long p0 = (long)c * chunk;
    if (p0 >= npix) return;
    const int p1 = (int)min((long)npix, p0 + chunk);
    int off = chunk_off[c];
    for (int p = (int)p0; p < p1; ++p) {
        pix_off[p] = off;
        off += pix_count[p];
    }
}

/* Final compositing.  One work-item per pixel.  Sorts the pixel's fragments by entry
 * depth (ties by face id, so the image does not depend on scheduling order) and
 * composites them front to back; alpha accumulates as a sum so faint pixels keep
 * their precision.  With VF_AOV also the first entry's depth (+inf: no fragment), the
 * pixel's cell steps over all its fragments, and its first opaque hit (an opaque isosurface, or the surface
 * behind the fragments; +inf: none). */
#ifdef VF_AOV
#define VF_COMPOSITE_AOV_IN , __global const int *frag_n, __global const real *frag_h
#define VF_COMPOSITE_AOV_OUT , __global real *depth, __global int *steps, __global real *hit
#else
#define VF_COMPOSITE_AOV_IN
#define VF_COMPOSITE_AOV_OUT
#endif
/* VF_SURFACE: the pixel's surface colour (rgb, 1 where a surface is hit, else 0), composited behind the
 * fragments, which ended at it (VTK's intermixed geometry). */
#if defined(VF_SURFACE) && defined(VF_AOV)   /* and its depth: a surface is a hit (the `hit` AOV) */
#define VF_COMPOSITE_SURF , __global const real4 *surf_c, __global const real *surf_t
#elif defined(VF_SURFACE)
#define VF_COMPOSITE_SURF , __global const real4 *surf_c
#else
#define VF_COMPOSITE_SURF
#endif
__kernel void composite(int npix, __global const int *pix_count, __global const int *pix_off,
                        __global const int *pix_fill, __global const real4 *frag_c,
                        __global const real *frag_z, __global const int *frag_k VF_COMPOSITE_AOV_IN,
                        __global real4 *image, __global int *stats VF_COMPOSITE_AOV_OUT VF_COMPOSITE_SURF)
{
    const int p = get_global_id(0);
    if (p >= npix) return;
    const int n = pix_count[p];
    const int filled = min(pix_fill[p], n);
    if (filled < n) atomic_add(&stats[VF_STAT_MISSING], n - filled);
    const int off = pix_off[p];
    real3 C = (real3)(R(0.0));
    real alpha = R(0.0), T = R(1.0);
    real lz = -VF_INF;
    int lk = INT_MIN;
    for (int r = 0; r < filled; ++r) {
        int best = -1;
        real bz = VF_INF;
        int bk = INT_MAX;
        for (int q = 0; q < filled; ++q) {
            const real z = frag_z[off + q];
            const int k = frag_k[off + q];
            const bool after = z > lz || (z == lz && k > lk);
            const bool before = z < bz || (z == bz && k < bk);
            if (after && before) { best = q; bz = z; bk = k; }
        }
        if (best < 0) break;
#ifdef VF_AOV
        if (r == 0) depth[p] = bz;
#endif
        const real4 f = frag_c[off + best];
        C += T * f.xyz;
        alpha += T * f.w;
        T *= R(1.0) - f.w;
        lz = bz; lk = bk;
    }
#ifdef VF_SURFACE
    const real4 sc = surf_c[p];
    if (sc.w > R(0.0)) { C += T * sc.xyz; alpha += T; }
#endif
    image[p] = (real4)(C, alpha);
#ifdef VF_AOV
    if (filled == 0) depth[p] = VF_INF;
    int s = 0;
    real h = VF_INF;   /* the first opaque hit: the nearest of the fragments' layers (disjoint along the ray) */
    for (int q = 0; q < filled; ++q) { s += frag_n[off + q]; h = fmin(h, frag_h[off + q]); }
#ifdef VF_SURFACE
    if (sc.w > R(0.0)) h = fmin(h, surf_t[p]);   /* ... or the surface behind them */
#endif
    steps[p] = s;
    hit[p] = h;
#endif
}
