/* Test-only entry kernels exposing single routines of the traversal core. */
#pragma OPENCL FP_CONTRACT OFF
#include "vf_frame.h"

__kernel void camera_layout(__global int *out)
{
    vf_camera c;
    __private char *b = (__private char *)&c;
    out[0] = sizeof(vf_camera);
    out[1] = (int)((__private char *)&c.origin - b);
    out[2] = (int)((__private char *)&c.right - b);
    out[3] = (int)((__private char *)&c.up - b);
    out[4] = (int)((__private char *)&c.forward - b);
    out[5] = (int)((__private char *)&c.scale - b);
    out[6] = (int)((__private char *)&c.size - b);
}

__kernel void camera_echo(__constant const vf_camera *cam, __global float4 *out, __global int4 *size)
{
    out[0] = cam->origin; out[1] = cam->right; out[2] = cam->up; out[3] = cam->forward; out[4] = cam->scale;
    size[0] = cam->size;
}

/* ray_esign on pairs of 2-D points: (ax, ay, bx, by) -> sign */
__kernel void esign_twin(__global const float4 *ab, __global int *sign)
{
    const int i = get_global_id(0);
    vf_pv a, b;
    a.x = ab[i].x; a.y = ab[i].y; b.x = ab[i].z; b.y = ab[i].w; a.z = b.z = a.s = b.s = 0.0f;
    float e;
    sign[i] = ray_esign(a, b, &e);
}

/* cam_ray for every pixel: origin and direction */
__kernel void ray_twin(__constant const vf_camera *cam, __global float4 *o, __global float4 *d)
{
    const int i = get_global_id(0), j = get_global_id(1);
    const vf_ray r = cam_ray(cam, i, j);
    const int p = j * cam->size.x + i;
    o[p] = (float4)(r.o, 0.0f);
    d[p] = (float4)(r.d, 0.0f);
}

/* The renderer's TF path at scalar values: tf_locate, tf_enter, tf_at (as a ray's first
 * segment and tf_seek run it).  out[i] = (r, g, b, tau) at s[i]. */
__kernel void tf_twin(__global const float *tf_s, __global const float4 *tf_v, int K, __global const float *s,
                      __global float4 *out)
{
    const int i = get_global_id(0);
    vf_tf tf; tf.s = tf_s; tf.v = tf_v; tf.K = K;
    vf_tf_interval iv;
    tf_enter(&tf, &iv, tf_locate(&tf, s[i]));
    out[i] = tf_at(&iv, s[i]);
}

/* The walk ea_segment does along a segment: from the interval holding s_from[i], step to the
 * neighbour in the direction of s[i] until one holds it, then evaluate there; k[i] = the
 * interval reached. */
__kernel void tf_walk_twin(__global const float *tf_s, __global const float4 *tf_v, int K,
                           __global const float *s_from, __global const float *s, __global float4 *out,
                           __global int *k)
{
    const int i = get_global_id(0);
    vf_tf tf; tf.s = tf_s; tf.v = tf_v; tf.K = K;
    vf_tf_interval iv;
    tf_enter(&tf, &iv, tf_locate(&tf, s_from[i]));
    for (int guard = 0; guard <= K && !tf_holds(&iv, s[i]); ++guard)
        tf_enter(&tf, &iv, s[i] >= iv.bhi ? iv.k + 1 : iv.k - 1);
    out[i] = tf_at(&iv, s[i]);
    k[i] = iv.k;
}
