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
#ifndef VF_PACKET_RAYS
#error "VF_PACKET_RAYS: rays per work-item (vfray.schedulers.packets sets it with VF_PACKET)"
#endif
/* The packet walk's ray source (vf_packet.h): the work-item's run of pairs, next .. end */
struct vf_source {
    __global const int *visible;
    __global const int2 *pairs;
    __global int *work;
    int next, end;
};

/* The next pair whose ray enters its face; rejected pairs are counted as in trace_pair */
VF_COLD bool source_next(vf_source *s, __constant const vf_camera *cam, const vf_mesh *m, const vf_tf *tf,
                         const vf_frags *fr, __global int *stats, vf_walk *w, int4 *q)
{
    const int W = cam->size.x;
    while (s->next < s->end) {
        const int k = s->next++;
        const int2 pr = s->pairs[k];
        const int hf = s->visible[pr.x];
        const vf_ray ray = cam_ray(cam, pr.y % W, pr.y / W);
        real4 A, B, C;
        mesh_face_points(m, hf, &A, &B, &C);
        if (!ray_enters_face(&ray, A, B, C)) { atomic_inc(&stats[VF_STAT_REJECTED]); s->work[k] = 0; continue; }
        if (!source_enter(s, k, cam, m, tf, fr, stats, w, &ray, pr.y, hf)) continue;
        *q = (int4)(k, hf, pr.y, 0);
        return true;
    }
    return false;
}

/* a pair's cell steps, as trace_pair books them */
void source_done(vf_source *s, int tag, int steps) { s->work[tag] = steps; }

/* trace_rays with packets: work-item gid casts the rays of pairs base + gid * VF_PACKET_RAYS .. (+
 * VF_PACKET_RAYS, up to n), VF_PACKET at a time (packet_trace, vf_packet.h); each ray's fragment and
 * work[] as above.
 *   NDRange  1-D, >= ceil(n / VF_PACKET_RAYS) work-items; group any size. */
__kernel void trace_rays(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                         __global const int *visible, __global const int2 *pairs, int base, int n,
                         VF_FRAG_ARGS, __global int *work, __global int *stats)
{
    const int gid = get_global_id(0);
    VF_TRACE_SETUP
    if (gid >= (n + VF_PACKET_RAYS - 1) / VF_PACKET_RAYS) return;
    vf_source src;
    src.visible = visible; src.pairs = pairs; src.work = work;
    src.next = base + gid * VF_PACKET_RAYS;
    src.end = base + min(n, (gid + 1) * VF_PACKET_RAYS);
    packet_trace(&src, cam, &m, &tf, &fr, stats);
}
#endif
