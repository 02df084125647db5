/* The precision every coordinate, scalar, depth and colour is computed in: one kernel source for
 * both, chosen at build time (vfray.precision: device differences are compile-time parameters,
 * never separate sources).  float32 by default; VF_DOUBLE builds float64 (`--precision double`:
 * for meshes whose smallest cells float32 positions cannot hold), which needs cl_khr_fp64.
 *   real, real2, real3, real4   the working scalar and vectors
 *   R(x)                        a literal in that precision (R(0.5): 0.5f, or 0.5 in double); a
 *                               bare float literal would make OpenCL's built-ins ambiguous in double
 *   VF_INF                      +infinity in that precision
 * Integers (ids, counts, the statistics) are the same in both. */
#ifndef VF_REAL_H
#define VF_REAL_H
#pragma OPENCL FP_CONTRACT OFF

#ifdef VF_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
typedef double2 real2;
typedef double3 real3;
typedef double4 real4;
#define R(x) x
#define VF_INF ((double)INFINITY)
#else
typedef float real;
typedef float2 real2;
typedef float3 real3;
typedef float4 real4;
#define R(x) x##f
#define VF_INF INFINITY
#endif

#endif
