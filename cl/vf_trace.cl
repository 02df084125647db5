/* Ray-list distribution: one work-item per ray of a (visible face, pixel) list, built on
 * the device by scan_faces (scheduler `ray`) or on the host as pixLists (`pixlist`,
 * VFRay-CPU-GPU, seed §5.2). */
#pragma OPENCL FP_CONTRACT OFF
#define VF_CACHE_SHARED   /* with VF_CACHE_SIZE > 0 the work-group shares one face-buffer cache */
#include "vf_frame.h"

#ifndef VF_PACKET
#define VF_PACKET 1
#endif
#if VF_CACHE_SIZE > 0 && VF_PACKET > 1
#error "packets keep one walk per lane; the face-buffer cache is tagged per ray: VF_PACKET must be 1 with a cache"
#endif

/* trace_rays: cast the rays pairs[base .. base + n) (Algorithm 1, lines 4-16, one ray each).
 *   NDRange  1-D, >= n work-items (padded to the group size; the extra ones only help flush).
 *   Group    any size.  With VF_CACHE_SIZE > 0 the group shares one cache in __local memory,
 *            re-tagged per ray by its visible face, so entries of another visible set count
 *            as flushed (§6.2: one pixel per worker, the cache flushed per visible face).
 *   Reads    cam, mesh, TF, visible, pairs (.x index into visible, .y pixel), pix_count, pix_off.
 *   Writes   one fragment per ray (pix_fill, frag_*), work[base + gid] = its cell steps (0 if
 *            rejected), stats (VF_STAT_*), cache_stats (hits, misses). */
__kernel void trace_rays(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                         __global const int *visible, __global const int2 *pairs, int base, int n,
                         VF_FRAG_ARGS, __global int *work, __global int *stats VF_CACHE_KERNEL_PARAMS)
{
    const int gid = get_global_id(0);
    VF_TRACE_SETUP
    VF_CACHE_OPEN_SHARED(-1)   /* tagged per ray below */
    if (gid >= n) return;
    const int2 pr = pairs[base + gid];
    const int hf = visible[pr.x];
    const int W = cam->size.x;
    const vf_ray ray = cam_ray(cam, pr.y % W, pr.y / W);
    float4 A, B, C;
    mesh_face_points(&m, hf, &A, &B, &C);
    if (!ray_enters_face(&ray, A, B, C)) { atomic_inc(&stats[VF_STAT_REJECTED]); work[base + gid] = 0; return; }
    VF_CACHE_RETAG(pr.x)
    work[base + gid] = frag_trace(&m, &tf, &fr, cam, &ray, pr.y, hf, stats VF_CACHE_ARG);
    VF_CACHE_CLOSE
}

#if VF_PACKET > 1
/* trace_packets: the same rays as trace_rays, VF_PACKET walks in flight per work-item.
 *   One ray's steps are a chain of dependent loads (tet, then vertex) and of dependent
 *   arithmetic; a CPU core runs them one after another at a fraction of its width.
 *   VF_PACKET independent walks stepped in turn give the core that many chains to overlap
 *   (the packets of seed §6.4's tiles, as lanes).  Each lane runs the very same walk_step,
 *   so images do not depend on the width, bitwise.  A lane whose ray ends takes the
 *   work-item's next ray, so short rays do not idle it.
 *   NDRange  1-D, >= ceil(n / VF_PACKET_RUN) work-items; work-item g casts the rays
 *            base + g * VF_PACKET_RUN .. + VF_PACKET_RUN (a run of one visible set, mostly).
 *   Reads/Writes as trace_rays (no cache). */
#define VF_PACKET_RUN (4 * VF_PACKET)
__kernel void trace_packets(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                            __global const int *visible, __global const int2 *pairs, int base, int n,
                            VF_FRAG_ARGS, __global int *work, __global int *stats)
{
    const int g = get_global_id(0);
    VF_TRACE_SETUP
    const int r1 = min(n, (g + 1) * VF_PACKET_RUN);
    int next = g * VF_PACKET_RUN;
    const int W = cam->size.x;
    vf_walk w[VF_PACKET];
    int ray_of[VF_PACKET];   /* list index of each lane's ray; -1: idle */
    #pragma unroll
    for (int k = 0; k < VF_PACKET; ++k) ray_of[k] = -1;
    for (;;) {
        bool any = false;
        #pragma unroll
        for (int k = 0; k < VF_PACKET; ++k) {
            if (ray_of[k] >= 0 && !walk_step(&w[k], &m, &tf, stats)) {   /* ended: store its fragment */
                const int2 pr = pairs[base + ray_of[k]];
                frag_write(&fr, stats, pr.y, w[k].t_entry, visible[pr.x], &w[k].acc);
                work[base + ray_of[k]] = w[k].acc.steps;
                ray_of[k] = -1;
            }
            while (ray_of[k] < 0 && next < r1) {                             /* idle: take the next ray */
                const int q = next++;
                const int2 pr = pairs[base + q];
                const int b = visible[pr.x];
                const vf_ray ray = cam_ray(cam, pr.y % W, pr.y / W);
                float4 A, B, C;
                mesh_face_points(&m, b, &A, &B, &C);
                if (!ray_enters_face(&ray, A, B, C)) {
                    atomic_inc(&stats[VF_STAT_REJECTED]);
                    work[base + q] = 0;
                    continue;
                }
                walk_enter(&w[k], &m, &tf, &ray, cam->scale.z, b);
                ray_of[k] = q;
            }
            any = any || ray_of[k] >= 0;
        }
        if (!any) break;
    }
}
#endif
