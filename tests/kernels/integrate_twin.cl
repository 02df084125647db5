/* Test kernels for vf_integrate.h / vf_special.h: one work-item per input, 1-D NDRange of
 * any size, no work-group assumptions.  Each reads x[i] and writes out[i] only. */
#pragma OPENCL FP_CONTRACT OFF
#include "vf_integrate.h"

/* x[i] = (x_f, x_b) -> out[i] = (w_f, w_b, ea_alpha, 0) */
__kernel void ea_weights_twin(__global const float2 *x, __global float4 *out)
{
    const size_t i = get_global_id(0);
    const float2 v = x[i];
    const float2 w = ea_weights(v.x, v.y);
    out[i] = (float4)(w.x, w.y, ea_alpha(v.x, v.y), 0.0f);
}

__kernel void sf_erfcx_twin(__global const float *x, __global float *out)
{
    const size_t i = get_global_id(0);
    out[i] = sf_erfcx(x[i]);
}

__kernel void sf_dawson_twin(__global const float *x, __global float *out)
{
    const size_t i = get_global_id(0);
    out[i] = sf_dawson(x[i]);
}

/* Cost probe: reps calls per work-item on x[i] scaled by 1 or 1 - 2^-11 alternately, so every
 * call stays in x[i]'s regime and none can be hoisted.  what: 0 ea_weights, 1 exp(-s) alone
 * (the unit of cost), 2 ea_alpha.  out[i] = the sum of the results. */
__kernel void ea_weights_bench(__global const float2 *x, __global float *out, int reps, int what)
{
    const size_t i = get_global_id(0);
    const float2 v = x[i];
    float acc = 0.0f, f = 1.0f;
    for (int r = 0; r < reps; ++r) {
        const float xf = v.x * f, xb = v.y * f;
        if (what == 0) {
            const float2 w = ea_weights(xf, xb);
            acc += w.x + w.y;
        } else if (what == 1) {
            acc += exp(-(0.5f * xf + 0.5f * xb));
        } else {
            acc += ea_alpha(xf, xb);
        }
        f = f == 1.0f ? 0.99951172f : 1.0f;
    }
    out[i] = acc;
}
