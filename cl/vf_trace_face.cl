/* Face distribution: VFRay-GPU (seed §5.1, Maximo et al. 2008), one work-item per visible
 * face, which scan-converts its bounding box and casts its whole visible set; with a
 * face-buffer cache, VFRay-Cell-Face's (§6.3). */
#pragma OPENCL FP_CONTRACT OFF
#include "vf_frame.h"
#ifdef VF_PACKET
#include "vf_packet.h"
#endif

/* trace_faces: visible faces base .. base + n, Algorithm 1 lines 2-17 each.
 *   NDRange  1-D, >= n work-items (padded to the group size; the extra ones return at once).
 *   Group    any size.  With VF_CACHE_SIZE > 0 each work-item owns a VF_CACHE_SIZE-entry slice
 *            of the __local arrays (group size x VF_CACHE_SIZE entries in all), flushed as
 *            its visible face starts.
 *   Reads    cam, mesh, TF, visible, bbox, pix_count, pix_off.
 *   Writes   a fragment per ray of the visible set (pix_fill, frag_*), work_pix[v] and
 *            work_steps[v] (pixels and cell steps of face v: the load balance), stats,
 *            cache_stats (hits, misses). */
#ifndef VF_PACKET
__kernel void trace_faces(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                          __global const int *visible, __global const int4 *bbox, int base, int n,
                          VF_FRAG_ARGS, __global int *work_pix, __global int *work_steps, __global int *stats
                          VF_CACHE_KERNEL_PARAMS)
{
    const int v = base + get_global_id(0);
    if (get_global_id(0) >= n) return;
    VF_TRACE_SETUP
    VF_CACHE_OPEN_PRIVATE(v)   /* flushed: a new visible set */
    const int hf = visible[v];
    real4 A, B, C;
    mesh_face_points(&m, hf, &A, &B, &C);
    const int4 box = bbox[v];
    const int W = cam->size.x;
    int pix = 0, steps = 0;
    for (int j = box.y; j < box.w; ++j)       /* scan conversion of the box: the visible set */
        for (int i = box.x; i < box.z; ++i) {
            const vf_ray ray = cam_ray(cam, i, j);
            if (!ray_enters_face(&ray, A, B, C)) continue;
            ++pix;
            steps += frag_trace(&m, &tf, &fr, cam, &ray, j * W + i, hf, stats VF_CACHE_ARG);
        }
    work_pix[v] = pix;
    work_steps[v] = steps;
    VF_CACHE_CLOSE
}
#else
/* The packet walk's ray source (vf_packet.h): the work-item's run of visible faces, each face's box scanned
 * as trace_faces scans it */
struct vf_source {
    __global const int *visible;
    __global const int4 *bbox;
    __global int *work_pix, *work_steps;
    int v, end;                /* the current visible face (end: past the run) */
    int hf;
    real4 A, B, C;
    int x0, y0, bw, area, k;   /* its box (x0, y0) + bw wide, area pixels; k: the next */
};

VF_COLD bool source_next(vf_source *s, __constant const vf_camera *cam, const vf_mesh *m, const vf_tf *tf,
                         const vf_frags *fr, __global int *stats, vf_walk *w, int4 *q)
{
    for (;;) {
        if (s->k >= s->area) {   /* the run's next face: its books start at 0 before any of its rays end */
            if (++s->v >= s->end) return false;
            s->work_pix[s->v] = s->work_steps[s->v] = 0;
            s->hf = s->visible[s->v];
            mesh_face_points(m, s->hf, &s->A, &s->B, &s->C);
            const int4 box = s->bbox[s->v];
            s->x0 = box.x; s->y0 = box.y; s->bw = box.z - box.x;
            s->area = s->bw * (box.w - box.y);
            s->k = 0;
            continue;
        }
        const int k = s->k++;
        const int i = s->x0 + k % s->bw, j = s->y0 + k / s->bw;
        const vf_ray ray = cam_ray(cam, i, j);
        if (!ray_enters_face(&ray, s->A, s->B, s->C)) continue;
        const int p = j * cam->size.x + i;
        if (!source_enter(s, s->v, cam, m, tf, fr, stats, w, &ray, p, s->hf)) continue;
        *q = (int4)(s->v, s->hf, p, 0);
        return true;
    }
}

/* a ray of visible face TAG: its face's books (only this work-item writes them) */
void source_done(vf_source *s, int tag, int steps) { s->work_pix[tag] += 1; s->work_steps[tag] += steps; }

/* trace_faces with packets: work-item gid takes the RUN visible faces base + gid * run .. (up to n), their
 * rays VF_PACKET at a time (packet_trace, vf_packet.h); fragments, work_pix[v] and work_steps[v] as above.
 * A run of several faces keeps the lanes full where visible sets are smaller than a packet; no face-buffer
 * cache.
 *   NDRange  1-D, >= ceil(n / run) work-items; group any size. */
__kernel void trace_faces(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                          __global const int *visible, __global const int4 *bbox, int base, int n, int run,
                          VF_FRAG_ARGS, __global int *work_pix, __global int *work_steps, __global int *stats)
{
    const int gid = get_global_id(0);
    if (gid >= (n + run - 1) / run) return;
    VF_TRACE_SETUP
    vf_source src;
    src.visible = visible; src.bbox = bbox; src.work_pix = work_pix; src.work_steps = work_steps;
    src.v = base + gid * run - 1;
    src.end = base + min(n, (gid + 1) * run);
    src.k = src.area = 0;
    packet_trace(&src, cam, &m, &tf, &fr, stats);
}
#endif
