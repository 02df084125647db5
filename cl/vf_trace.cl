/* Ray-list distribution: one work-item per ray of a (visible face, pixel) list, built on
 * the device by scan_faces (scheduler `ray`) or on the host as pixLists (`pixlist`,
 * VFRay-CPU-GPU, seed §5.2). */
#pragma OPENCL FP_CONTRACT OFF
#define VF_CACHE_SHARED   /* with VF_CACHE_SIZE > 0 the work-group shares one face-buffer cache */
#include "vf_frame.h"
#ifdef VF_PACKET
#include "vf_packet.h"
#endif

/* The ray of pair Q, traced alone (walk_enter, walk_step): its fragment and its cell steps in work[Q]. */
inline void trace_pair(__constant const vf_camera *cam, const vf_mesh *m, const vf_tf *tf, const vf_frags *fr,
                       __global const int *visible, __global const int2 *pairs, int q, __global int *work,
                       __global int *stats VF_CACHE_PARAM)
{
    const int2 pr = pairs[q];
    const int hf = visible[pr.x];
    const int W = cam->size.x;
    const vf_ray ray = cam_ray(cam, pr.y % W, pr.y / W);
    real4 A, B, C;
    mesh_face_points(m, hf, &A, &B, &C);
    if (!ray_enters_face(&ray, A, B, C)) { atomic_inc(&stats[VF_STAT_REJECTED]); work[q] = 0; return; }
    VF_CACHE_RETAG(pr.x)
    work[q] = frag_trace(m, tf, fr, cam, &ray, pr.y, hf, stats VF_CACHE_ARG);
}

/* trace_rays: cast the rays pairs[base .. base + n) (Algorithm 1, lines 4-16, one ray each).
 *   NDRange  1-D, >= n work-items (padded to the group size; the extra ones only help flush).
 *   Group    any size.  With VF_CACHE_SIZE > 0 the group shares one cache in __local memory,
 *            re-tagged per ray by its visible face, so entries of another visible set count
 *            as flushed (§6.2: one pixel per worker, the cache flushed per visible face).
 *   Reads    cam, mesh, TF, visible, pairs (.x index into visible, .y pixel), pix_count, pix_off.
 *   Writes   one fragment per ray (pix_fill, frag_*), work[base + gid] = its cell steps (0 if
 *            rejected), stats (VF_STAT_*), cache_stats (hits, misses). */
#ifndef VF_PACKET
__kernel void trace_rays(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                         __global const int *visible, __global const int2 *pairs, int base, int n,
                         VF_FRAG_ARGS, __global int *work, __global int *stats VF_CACHE_KERNEL_PARAMS)
{
    const int gid = get_global_id(0);
    VF_TRACE_SETUP
    VF_CACHE_OPEN_SHARED(-1)   /* tagged per ray below */
    if (gid >= n) return;
    trace_pair(cam, &m, &tf, &fr, visible, pairs, base + gid, work, stats VF_CACHE_ARG);
    VF_CACHE_CLOSE
}
#else
/* The work-item's next ray (pair *next, up to END) that enters its face, entered into W (walk_enter): its
 * pair, face and pixel in Q (x, y, z); false when none is left.  Rejected pairs are counted as in
 * trace_pair.  A call: the entry's code stays out of the vector loop's (and its build time). */
VF_COLD bool next_walk(__constant const vf_camera *cam, const vf_mesh *m, const vf_tf *tf, __global const int *visible,
                       __global const int2 *pairs, int *next, int end, __global int *work, __global int *stats,
                       vf_walk *w, int4 *q)
{
    const int W = cam->size.x;
    while (*next < end) {
        const int k = (*next)++;
        const int2 pr = pairs[k];
        const int hf = visible[pr.x];
        const vf_ray ray = cam_ray(cam, pr.y % W, pr.y / W);
        real4 A, B, C;
        mesh_face_points(m, hf, &A, &B, &C);
        if (!ray_enters_face(&ray, A, B, C)) { atomic_inc(&stats[VF_STAT_REJECTED]); work[k] = 0; continue; }
        walk_enter(w, m, tf, &ray, cam->scale.z, hf);
        *q = (int4)(k, hf, pr.y, 0);
        return true;
    }
    return false;
}

/* Lane L takes the work-item's next ray, or is left empty */
VF_INLINE void packet_fill(vf_packet *P, int l, __constant const vf_camera *cam, const vf_mesh *m, const vf_tf *tf,
                           __global const int *visible, __global const int2 *pairs, int *next, int end,
                           __global int *work, __global int *stats)
{
    vf_walk w;
    int4 q;
    if (!next_walk(cam, m, tf, visible, pairs, next, end, work, stats, &w, &q)) { P->live[l] = 0; return; }
    packet_put(P, l, &w, m);
    P->q[l] = q.x; P->hf[l] = q.y; P->pix[l] = q.z;
}

/* Lane L's step as walk_step takes it (the vector step could not: vf_packet.h); false once its walk ended.
 * A call, as packet_fill: the rare paths stay out of the vector loop's code (and its build time). */
VF_COLD bool packet_slow_step(vf_packet *P, int l, float tmin, const vf_mesh *m, const vf_tf *tf, __global int *stats)
{
    vf_walk w;
    packet_get(P, l, tmin, &w);
    const bool go = walk_step(&w, m, tf, stats);
    packet_put(P, l, &w, m);
    return go;
}

/* trace_rays with packets: work-item gid casts the rays of pairs base + gid * VF_PACKET_RAYS .. (+
 * VF_PACKET_RAYS, up to n), VF_PACKET at a time (vf_packet.h); each ray's fragment and work[] as above.
 * Perspective frames trace them one by one.
 *   NDRange  1-D, >= ceil(n / VF_PACKET_RAYS) work-items; group any size. */
__kernel void trace_rays(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                         __global const int *visible, __global const int2 *pairs, int base, int n,
                         VF_FRAG_ARGS, __global int *work, __global int *stats)
{
    const int gid = get_global_id(0);
    VF_TRACE_SETUP
    if (gid >= (n + VF_PACKET_RAYS - 1) / VF_PACKET_RAYS) return;
    int next = base + gid * VF_PACKET_RAYS;
    const int end = base + min(n, (gid + 1) * VF_PACKET_RAYS);
    if (cam_is_perspective(cam)) {
        for (; next < end; ++next) trace_pair(cam, &m, &tf, &fr, visible, pairs, next, work, stats);
        return;
    }
    const float tmin = cam->scale.z;

    /* Every lane starts empty.  Each round: lanes whose walk ended write their fragment and take the next
     * ray; then the vector steps run, on a copy held in registers (P, whose lanes the loop indexes, lives in
     * memory: indexed by a variable lane, all of it would), until a lane is slow or done.  Empty lanes hold
     * tet 0 and vertex ids 0, so their (unused) reads stay in range. */
    vf_packet P;
    P.live = P.T = P.A = P.B = P.C = P.D = (intP)(0);
    for (int i = 0; i < VF_TET_WORDS; ++i) P.tw[i] = (uintP)(0);
    intP slow = (intP)(0), done = (intP)(-1);
    for (;;) {
        for (int l = 0; l < VF_PACKET; ++l) {
            if (slow[l]) {
                if (packet_slow_step(&P, l, tmin, &m, &tf, stats)) continue;
            } else if (!done[l]) {
                continue;
            }
            if (P.live[l]) packet_finish(&P, l, &fr, work, stats);
            packet_fill(&P, l, cam, &m, &tf, visible, pairs, &next, end, work, stats);
        }
        if (!any(P.live)) break;
        vf_packet R = P;
        do {
            packet_step(&R, &m, &tf, tmin, &slow, &done);
        } while (!any(slow | done));
        P = R;
    }
}
#endif
