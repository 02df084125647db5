/* VFRay-GPU (seed §5.1, Maximo et al. 2008): one work-item per visible face scan-converts
 * its bounding box and casts every ray of its visible set.  NDRange: n faces (padded to
 * the group size).  Reads the mesh, TF, visible faces and boxes; writes fragments and,
 * per work-item, the pixels and cell steps it did (load imbalance).  With VF_CACHE_SIZE
 * each work-item owns a slice of __local memory as its face-buffer cache, flushed when
 * its visible face starts (§6.2: VFRay-Cell-Face). */
#pragma OPENCL FP_CONTRACT OFF
#include "vf_frame.h"

__kernel void trace_faces(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                          __global const int *visible, __global const int4 *bbox, int base, int n,
                          VF_FRAG_ARGS, __global int *work_pix, __global int *work_steps, __global int *stats
#if VF_CACHE_SIZE > 0
                          , __local int *c_key, __local int *c_tag, __local float4 *c_plane, __local float4 *c_grad,
                          __global int *cache_stats
#endif
                          )
{
    const int v = base + get_global_id(0);
    if (get_global_id(0) >= n) return;
    VF_SETUP_MESH_TF
    const int hf = visible[v];
    float4 A, B, C;
    mesh_face_points(&m, hf, &A, &B, &C);
    const int4 box = bbox[v];
    const int W = cam->size.x;
#if VF_CACHE_SIZE > 0
    const int o = get_local_id(0) * VF_CACHE_SIZE;
    vf_cache cache_;
    vf_cache *cache = &cache_;
    cache->key = c_key + o; cache->tag = c_tag + o; cache->plane = c_plane + o; cache->grad = c_grad + o;
    cache->cur_tag = v;
    for (int e = 0; e < VF_CACHE_SIZE; ++e) cache->key[e] = -1;   /* flush: a new visible set */
#endif
    int pix = 0, steps = 0, hits = 0, misses = 0;
    for (int j = box.y; j < box.w; ++j)
        for (int i = box.x; i < box.z; ++i) {
            const vf_ray ray = cam_ray(cam, i, j);
            if (!ray_enters_face(&ray, A, B, C)) continue;
            ++pix;
            steps += ray_cast(&m, &tf, cam, &ray, j * W + i, hf, pix_count, pix_off, pix_fill, frag_c, frag_z,
                              frag_k, stats VF_CACHE_ARG, &hits, &misses);
        }
    work_pix[v] = pix;
    work_steps[v] = steps;
#if VF_CACHE_SIZE > 0
    atomic_add(&cache_stats[0], hits);
    atomic_add(&cache_stats[1], misses);
#endif
}
