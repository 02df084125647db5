/* Piecewise-linear transfer function on merged breakpoints: colour and extinction are
 * both linear between consecutive breakpoints, clamped beyond the ends. */
#ifndef VF_TF_H
#define VF_TF_H
#pragma OPENCL FP_CONTRACT OFF

typedef struct {
    __global const float *s;   /* K sorted breakpoints */
    __global const float4 *v;  /* K values (r, g, b, tau) */
    int K;
} vf_tf;

/* interval index k with s_k <= s < s_{k+1}; -1 below the first, K-1 from the last on */
inline int tf_locate(const vf_tf *tf, float s)
{
    int lo = -1, hi = tf->K - 1;          /* invariant: s_lo <= s (lo=-1: -inf), s < s_{hi+1} */
    while (lo < hi) {
        const int mid = (lo + hi + 1) >> 1;
        if (tf->s[mid] <= s) lo = mid; else hi = mid - 1;
    }
    return lo;
}

inline float4 tf_eval(const vf_tf *tf, int k, float s)
{
    if (k < 0) return tf->v[0];
    if (k >= tf->K - 1) return tf->v[tf->K - 1];
    const float s0 = tf->s[k], s1 = tf->s[k + 1];
    const float w = s1 > s0 ? clamp((s - s0) / (s1 - s0), 0.0f, 1.0f) : 1.0f;  /* zero width: a step */
    const float4 a = tf->v[k], b = tf->v[k + 1];
    return a + w * (b - a);
}

#endif
