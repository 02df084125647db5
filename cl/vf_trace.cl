/* Ray-list distribution: one work-item casts one ray of a (visible face, pixel) list,
 * built on the device by scan_faces (scheduler `ray`) or on the host (`pixlist`, seed
 * §5.2).  NDRange: n work-items (any group size; a multiple of it is padded).  Reads the
 * mesh, TF and list; writes one fragment per ray and the ray's cell steps in `work`.
 * With VF_CACHE_SIZE > 0 the work-group shares one face-buffer cache in __local memory,
 * tagged by visible face so entries of another visible set count as flushed (§6.2). */
#pragma OPENCL FP_CONTRACT OFF
#ifdef VF_CACHE_SIZE
#if VF_CACHE_SIZE > 0
#define VF_CACHE_SHARED
#endif
#endif
#include "vf_frame.h"

__kernel void trace_rays(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                         __global const int *visible, __global const int2 *pairs, int base, int n,
                         VF_FRAG_ARGS, __global int *work, __global int *stats
#if VF_CACHE_SIZE > 0
                         , __local int *c_key, __local int *c_tag, __local float4 *c_plane, __local float4 *c_grad,
                         __global int *cache_stats
#endif
                         )
{
    const int gid = get_global_id(0);
    VF_SETUP_MESH_TF
#if VF_CACHE_SIZE > 0
    vf_cache cache_;
    vf_cache *cache = &cache_;
    cache->key = c_key; cache->tag = c_tag; cache->plane = c_plane; cache->grad = c_grad;
    for (int e = get_local_id(0); e < VF_CACHE_SIZE; e += get_local_size(0)) c_key[e] = -1;
    barrier(CLK_LOCAL_MEM_FENCE);
#endif
    if (gid >= n) return;
    const int2 pr = pairs[base + gid];
    const int hf = visible[pr.x];
    const int W = cam->size.x;
    const vf_ray ray = cam_ray(cam, pr.y % W, pr.y / W);
    float4 A, B, C;
    mesh_face_points(&m, hf, &A, &B, &C);
    if (!ray_enters_face(&ray, A, B, C)) { atomic_inc(&stats[VF_STAT_REJECTED]); work[base + gid] = 0; return; }
    int hits = 0, misses = 0;
#if VF_CACHE_SIZE > 0
    cache->cur_tag = pr.x;   /* entries of another visible set count as flushed */
#endif
    work[base + gid] = ray_cast(&m, &tf, cam, &ray, pr.y, hf, pix_count, pix_off, pix_fill, frag_c, frag_z,
                                frag_k, stats VF_CACHE_ARG, &hits, &misses);
#if VF_CACHE_SIZE > 0
    atomic_add(&cache_stats[0], hits);
    atomic_add(&cache_stats[1], misses);
#endif
}
