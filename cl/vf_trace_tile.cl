/* VFRay-Cell-Tile (seed §6.4): one work-group per tile set, a run of visible faces grouped
 * by screen tile and cut into sets of similar pixel count.  NDRange: nsets x L (L = group
 * size).  The group walks its faces in order; its work-items stride over each face's box.
 * With VF_CACHE_SIZE the face-buffer cache is shared by the group in __local memory and
 * kept across the whole set (flushed between sets: one set per group).  Writes fragments
 * and, per work-item, pixels and cell steps (the host sums them per group). */
#pragma OPENCL FP_CONTRACT OFF
#if VF_CACHE_SIZE > 0
#define VF_CACHE_SHARED
#endif
#include "vf_frame.h"

__kernel void trace_sets(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                         __global const int *visible, __global const int4 *bbox,
                         __global const int4 *set_faces, __global const int *set_start, int base_set,
                         VF_FRAG_ARGS, __global int *work_pix, __global int *work_steps, __global int *stats
#if VF_CACHE_SIZE > 0
                         , __local int *c_key, __local int *c_tag, __local float4 *c_plane, __local float4 *c_grad,
                         __global int *cache_stats
#endif
                         )
{
    const int set = base_set + get_group_id(0);
    const int lid = get_local_id(0), L = get_local_size(0);
    VF_SETUP_MESH_TF
#if VF_CACHE_SIZE > 0
    vf_cache cache_;
    vf_cache *cache = &cache_;
    cache->key = c_key; cache->tag = c_tag; cache->plane = c_plane; cache->grad = c_grad;
    cache->cur_tag = set;
    for (int e = lid; e < VF_CACHE_SIZE; e += L) c_key[e] = -1;  /* flush: a new set */
    barrier(CLK_LOCAL_MEM_FENCE);
#endif
    const int W = cam->size.x;
    int pix = 0, steps = 0, hits = 0, misses = 0;
    const int f0 = set_start[set], f1 = set_start[set + 1];
    for (int q = f0; q < f1; ++q) {
        const int4 e = set_faces[q];   /* (visible face, first row, end row): big faces are split by rows */
        const int v = e.x;
        const int hf = visible[v];
        float4 A, B, C;
        mesh_face_points(&m, hf, &A, &B, &C);
        const int4 box = bbox[v];
        const int bw = box.z - box.x, area = bw * (e.z - e.y);
        for (int k = lid; k < area; k += L) {
            const int i = box.x + k % bw, j = e.y + k / bw;
            const vf_ray ray = cam_ray(cam, i, j);
            if (!ray_enters_face(&ray, A, B, C)) continue;
            ++pix;
            steps += ray_cast(&m, &tf, cam, &ray, j * W + i, hf, pix_count, pix_off, pix_fill, frag_c, frag_z,
                              frag_k, stats VF_CACHE_ARG, &hits, &misses);
        }
    }
    work_pix[set * L + lid] = pix;
    work_steps[set * L + lid] = steps;
#if VF_CACHE_SIZE > 0
    atomic_add(&cache_stats[0], hits);
    atomic_add(&cache_stats[1], misses);
#endif
}
