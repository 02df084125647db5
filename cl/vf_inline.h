/* VF_INLINE: the hot path's functions are inlined whatever their size.  LLVM's heuristics
 * otherwise keep walk_step, seg_integrate and ea_weights as calls, so every step passes the
 * walk's state through memory (docs/results.md, "Kernel notes", has the measurements). */
#ifndef VF_INLINE_H
#define VF_INLINE_H
#pragma OPENCL FP_CONTRACT OFF
#define VF_INLINE inline __attribute__((always_inline))
/* VF_COLD: the rare paths (Gauss-Legendre and closed-form weights, the special functions, the
 * TF table search) stay calls: inlined at every call site they lengthen each kernel's build
 * for no speed. */
#define VF_COLD __attribute__((noinline))
#endif
