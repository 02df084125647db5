/* VF_INLINE: the hot path's functions are inlined whatever their size.  LLVM's heuristics
 * otherwise keep walk_step, seg_integrate and ea_weights as calls (measured with perf on
 * PoCL: 75 % of the traversal's samples in three out-of-line functions), so every step
 * passes the walk's state through memory.  Inlining cut a cell step from ~270 to ~220
 * cycles (Blunt Fin paper-z, one thread). */
#ifndef VF_INLINE_H
#define VF_INLINE_H
#pragma OPENCL FP_CONTRACT OFF
#define VF_INLINE inline __attribute__((always_inline))
/* VF_COLD: the rare paths (Gauss-Legendre and closed-form weights, the special functions, the
 * TF table search) stay calls: inlined at every call site they doubled each kernel's build
 * time (~0.7 to ~1.3 s) for no speed. */
#define VF_COLD __attribute__((noinline))
#endif
