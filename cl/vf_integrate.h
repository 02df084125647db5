/* Exact emission-absorption integral over one piece of a ray segment on which extinction
 * and colour are linear in t (Williams & Max 1992, "A volume density optical model";
 * the same integral as VTK's vtkUnstructuredGridLinearRayIntegrator).
 *
 * With x_f = D tau_f, x_b = D tau_b (optical depths at the piece's ends, D its length) the
 * optical depth from the front to the fraction u of the piece is
 *   phi(u) = x_f u + (x_b - x_f) u^2 / 2,   phi(1) = s = (x_f + x_b)/2,   zeta = e^-s,
 * and integrating C = int c tau T dt by parts gives
 *   C = c_f w_f + c_b w_b,  w_f = 1 - Psi,  w_b = Psi - zeta,  Psi = int_0^1 e^-phi(u) du,
 *   w_f = int_0^1 (1-u) phi'(u) e^-phi(u) du,  w_b = int_0^1 u phi'(u) e^-phi(u) du,
 * so the piece's opacity is w_f + w_b = 1 - zeta.  Nothing is sampled: the regimes below
 * all evaluate this integral to a few float32 ulps (measured <= 4e-7 relative, 2e-7
 * absolute: tests/test_integrate.py), chosen by s:
 *   s <= 1/4   bivariate Taylor series, no transcendental call, ~1 exp's time (most steps);
 *   s <= 1, 2  Gauss-Legendre, 6 or 8 nodes, on the positive integrands above, 1 exp per
 *              node: the integrand is entire, so the rule converges geometrically;
 *   s > 2      closed forms in erfcx / Dawson (vf_special.h): 1 exp, 1 sqrt.
 * The closed forms cancel for thin pieces (Psi -> 1 and w ~ s: relative error ~ 1e-6/s in
 * float32, 1.6e-5 at s = 1/8), which is why the series and the quadrature exist.
 * float64 builds (VF_DOUBLE, vf_real.h) use the same series truncated for float64 (terms below
 * 1e-17 dropped) to s = 1/32, then Gauss-Legendre, 8 nodes to s = 1/4 and 12 to s = 2 (relative
 * error < 1e-16, measured against mpmath: scripts/gen_special_coeffs.py), and the closed forms with
 * vf_special.h's float64 functions. */
#ifndef VF_INTEGRATE_H
#define VF_INTEGRATE_H
#pragma OPENCL FP_CONTRACT OFF
#include "vf_inline.h"

#include "vf_real.h"
#include "vf_special.h"
#include "vf_tf.h"

#ifndef VF_DOUBLE   /* float32: the series and two Gauss-Legendre rules below s = 2 */
/* BEGIN GENERATED ea_series (scripts/gen_special_coeffs.py) */
#define EA_S_POLY 2.500000000e-01f   /* s <= this: series; terms below 1e-08 of the weight at s = EA_S_POLY dropped */
/* alpha(s) = 1 - e^-s = s + s (s (-1/2 + s/6 - ...)), Taylor, 7 terms, Horner in fma; the leading s is added in the last fma */
#define EA_SERIES_ALPHA(s, K) fma(s, s * (fma(s, fma(s, fma(s, fma(s, fma(s, K(1.984127011e-04f), K(-1.388888923e-03f)), K(8.333333768e-03f)), K(-4.166666791e-02f)), K(1.666666716e-01f)), K(-5.000000000e-01f))), s)
VF_INLINE float ea_series_alpha(float s) { return EA_SERIES_ALPHA(s, ); }
/* D = w_f - w_b = s^2 P_0(s) + delta (P_1(s) + delta (P_2(s) + ...)), exact rational Taylor coefficients; 27 terms */
#define EA_SERIES_D(s, delta, K) fma(delta, fma(delta, fma(delta, fma(delta, fma(delta, K(-6.012506219e-06f), fma(s, fma(s, K(-1.803751729e-05f), K(6.613756705e-05f)), K(-1.322751341e-04f))), fma(s, fma(s, fma(s, K(6.613756705e-05f), K(-3.306878207e-04f)), K(1.190476236e-03f)), K(-2.380952472e-03f))), fma(s, fma(s, fma(s, fma(s, fma(s, K(2.314814810e-05f), K(-1.653439103e-04f)), K(9.920635493e-04f)), K(-4.761904944e-03f)), K(1.666666754e-02f)), K(-3.333333507e-02f))), fma(s, fma(s, fma(s, fma(s, fma(s, fma(s, K(-3.858024866e-05f), K(2.976190590e-04f)), K(-1.984127099e-03f)), K(1.111111138e-02f)), K(-5.000000075e-02f)), K(1.666666716e-01f)), K(-3.333333433e-01f))), (s * s) * (fma(s, fma(s, fma(s, fma(s, fma(s, K(-1.488095295e-04f), K(9.920635493e-04f)), K(-5.555555690e-03f)), K(2.500000037e-02f)), K(-8.333333582e-02f)), K(1.666666716e-01f))))
VF_INLINE float ea_series_D(float s, float delta) { return EA_SERIES_D(s, delta, ); }
/* END GENERATED ea_series */

/* BEGIN GENERATED ea_series_thin (scripts/gen_special_coeffs.py) */
#define EA_S_THIN 3.125000000e-02f   /* s <= this: series; terms below 1e-08 of the weight at s = EA_S_THIN dropped */
/* alpha(s) = 1 - e^-s = s + s (s (-1/2 + s/6 - ...)), Taylor, 5 terms, Horner in fma; the leading s is added in the last fma */
#define EA_SERIES_ALPHA_THIN(s, K) fma(s, s * (fma(s, fma(s, fma(s, K(8.333333768e-03f), K(-4.166666791e-02f)), K(1.666666716e-01f)), K(-5.000000000e-01f))), s)
VF_INLINE float ea_series_alpha_thin(float s) { return EA_SERIES_ALPHA_THIN(s, ); }
/* D = w_f - w_b = s^2 P_0(s) + delta (P_1(s) + delta (P_2(s) + ...)), exact rational Taylor coefficients; 14 terms */
#define EA_SERIES_D_THIN(s, delta, K) fma(delta, fma(delta, fma(delta, fma(delta, K(-1.322751341e-04f), fma(s, K(1.190476236e-03f), K(-2.380952472e-03f))), fma(s, fma(s, K(-4.761904944e-03f), K(1.666666754e-02f)), K(-3.333333507e-02f))), fma(s, fma(s, fma(s, K(1.111111138e-02f), K(-5.000000075e-02f)), K(1.666666716e-01f)), K(-3.333333433e-01f))), (s * s) * (fma(s, fma(s, fma(s, K(-5.555555690e-03f), K(2.500000037e-02f)), K(-8.333333582e-02f)), K(1.666666716e-01f))))
VF_INLINE float ea_series_D_thin(float s, float delta) { return EA_SERIES_D_THIN(s, delta, ); }
/* END GENERATED ea_series_thin */

/* BEGIN GENERATED ea_series_ultra (scripts/gen_special_coeffs.py) */
#define EA_S_ULTRA 3.906250000e-03f   /* s <= this: series; terms below 1e-08 of the weight at s = EA_S_ULTRA dropped */
/* alpha(s) = 1 - e^-s = s + s (s (-1/2 + s/6 - ...)), Taylor, 3 terms, Horner in fma; the leading s is added in the last fma */
#define EA_SERIES_ALPHA_ULTRA(s, K) fma(s, s * (fma(s, K(1.666666716e-01f), K(-5.000000000e-01f))), s)
VF_INLINE float ea_series_alpha_ultra(float s) { return EA_SERIES_ALPHA_ULTRA(s, ); }
/* D = w_f - w_b = s^2 P_0(s) + delta (P_1(s) + delta (P_2(s) + ...)), exact rational Taylor coefficients; 8 terms */
#define EA_SERIES_D_ULTRA(s, delta, K) fma(delta, fma(delta, fma(delta, K(-2.380952472e-03f), fma(s, K(1.666666754e-02f), K(-3.333333507e-02f))), fma(s, fma(s, K(-5.000000075e-02f), K(1.666666716e-01f)), K(-3.333333433e-01f))), (s * s) * (fma(s, K(-8.333333582e-02f), K(1.666666716e-01f))))
VF_INLINE float ea_series_D_ultra(float s, float delta) { return EA_SERIES_D_ULTRA(s, delta, ); }
/* END GENERATED ea_series_ultra */

/* BEGIN GENERATED ea_gauss (scripts/gen_special_coeffs.py) */
/* node i: (u - u^2/2, u^2/2, 1 - u, u); weight i: (W (1-u), W u), W the Gauss-Legendre weight on [0,1] */
__constant float4 EA_GL_NODE[14] = {
    (float4)(3.319519758e-02f, 5.700458423e-04f, 9.662347436e-01f, 3.376524150e-02f),
    (float4)(1.550479233e-01f, 1.434738468e-02f, 8.306046724e-01f, 1.693953127e-01f),
    (float4)(3.082278073e-01f, 7.246259600e-02f, 6.193096042e-01f, 3.806903958e-01f),
    (float4)(4.275374115e-01f, 1.917721927e-01f, 3.806903958e-01f, 6.193096042e-01f),
    (float4)(4.856526256e-01f, 3.449520767e-01f, 1.693953127e-01f, 8.306046724e-01f),
    (float4)(4.994299412e-01f, 4.668048024e-01f, 3.376524150e-02f, 9.662347436e-01f),
    (float4)(1.965796016e-02f, 1.971119345e-04f, 9.801449180e-01f, 1.985507086e-02f),
    (float4)(9.649869800e-02f, 5.168064963e-03f, 8.983332515e-01f, 1.016667634e-01f),
    (float4)(2.090938538e-01f, 2.813993767e-02f, 7.627661824e-01f, 2.372337878e-01f),
    (float4)(3.249353170e-01f, 8.334737271e-02f, 5.917173028e-01f, 4.082826674e-01f),
    (float4)(4.166526198e-01f, 1.750646979e-01f, 4.082826674e-01f, 5.917173028e-01f),
    (float4)(4.718600512e-01f, 2.909061313e-01f, 2.372337878e-01f, 7.627661824e-01f),
    (float4)(4.948319495e-01f, 4.035013020e-01f, 1.016667634e-01f, 8.983332515e-01f),
    (float4)(4.998028874e-01f, 4.803420305e-01f, 1.985507086e-02f, 9.801449180e-01f),
};
__constant float2 EA_GL_WEIGHT[14] = {
    (float2)(8.276984096e-02f, 2.892406657e-03f),
    (float2)(1.498251259e-01f, 3.055565804e-02f),
    (float2)(1.448917985e-01f, 8.906517178e-02f),
    (float2)(8.906517178e-02f, 1.448917985e-01f),
    (float2)(3.055565804e-02f, 1.498251259e-01f),
    (float2)(2.892406657e-03f, 8.276984096e-02f),
    (float2)(4.960931838e-02f, 1.004949911e-03f),
    (float2)(9.988613427e-02f, 1.130437944e-02f),
    (float2)(1.196424142e-01f, 3.721090779e-02f),
    (float2)(1.073031351e-01f, 7.403875142e-02f),
    (float2)(7.403875142e-02f, 1.073031351e-01f),
    (float2)(3.721090779e-02f, 1.196424142e-01f),
    (float2)(1.130437944e-02f, 9.988613427e-02f),
    (float2)(1.004949911e-03f, 4.960931838e-02f),
};
#define EA_GL0_S 1.000000000e+00f   /* s <= this: 6 nodes from EA_GL_NODE[0] */
#define EA_GL0_FIRST 0
#define EA_GL0_N 6
#define EA_GL1_S 2.000000000e+00f   /* s <= this: 8 nodes from EA_GL_NODE[6] */
#define EA_GL1_FIRST 6
#define EA_GL1_N 8
/* END GENERATED ea_gauss */
#define EA_NODE EA_GL_NODE
#define EA_WEIGHT EA_GL_WEIGHT
#else   /* float64: series truncated for float64, then Gauss-Legendre (8 and 12 nodes) */
/* BEGIN GENERATED ea_gauss_double (scripts/gen_special_coeffs.py) */
/* node i: (u - u^2/2, u^2/2, 1 - u, u); weight i: (W (1-u), W u), W the Gauss-Legendre weight on [0,1] */
__constant double4 EA_GLD_NODE[20] = {
    (double4)(1.96579598141086269e-02, 1.97111937123283735e-04, 9.80144928248768088e-01, 1.98550717512319119e-02),
    (double4)(9.64986961172637353e-02, 5.16806517592289637e-03, 8.98333238706813364e-01, 1.01666761293186636e-01),
    (double4)(2.09093858286859696e-01, 2.81399367549758084e-02, 7.62766204958164495e-01, 2.37233795041835505e-01),
    (double4)(3.24935305867649182e-01, 8.33473728845259137e-02, 5.91717321247824835e-01, 4.08282678752175110e-01),
    (double4)(4.16652627115474072e-01, 1.75064694132350762e-01, 4.08282678752175165e-01, 5.91717321247824835e-01),
    (double4)(4.71860063245024219e-01, 2.90906141713140276e-01, 2.37233795041835505e-01, 7.62766204958164495e-01),
    (double4)(4.94831934824077113e-01, 4.03501303882736251e-01, 1.01666761293186636e-01, 8.98333238706813364e-01),
    (double4)(4.99802888062876705e-01, 4.80342040185891384e-01, 1.98550717512319119e-02, 9.80144928248768088e-01),
    (double4)(9.17718160046747042e-03, 4.25012761729078986e-05, 9.90780317123359566e-01, 9.21968287664037822e-03),
    (double4)(4.67921842490219425e-02, 1.14918756574065688e-03, 9.52058628185237454e-01, 4.79413718147626011e-02),
    (double4)(1.08430565484981117e-01, 6.61809741786653725e-03, 8.84951337097152346e-01, 1.15048662902847654e-01),
    (double4)(1.85052713999918461e-01, 2.12883088567727939e-02, 7.93658977143308686e-01, 2.06341022856691259e-01),
    (double4)(2.66129623793548931e-01, 4.99546267073609912e-02, 6.83915749499090064e-01, 3.16084250500909936e-01),
    (double4)(3.41731222046207705e-01, 9.56520736980578240e-02, 5.62616704255734401e-01, 4.37383295744265543e-01),
    (double4)(4.04347926301942162e-01, 1.58268777953792267e-01, 4.37383295744265599e-01, 5.62616704255734401e-01),
    (double4)(4.50045373292638995e-01, 2.33870376206451069e-01, 3.16084250500909936e-01, 6.83915749499090064e-01),
    (double4)(4.78711691143227203e-01, 3.14947286000081483e-01, 2.06341022856691314e-01, 7.93658977143308686e-01),
    (double4)(4.93381902582133436e-01, 3.91569434515018910e-01, 1.15048662902847654e-01, 8.84951337097152346e-01),
    (double4)(4.98850812434259328e-01, 4.53207815750978127e-01, 4.79413718147625456e-02, 9.52058628185237454e-01),
    (double4)(4.99957498723827110e-01, 4.90822818399532457e-01, 9.21968287664043373e-03, 9.90780317123359566e-01),
};
__constant double2 EA_GLD_WEIGHT[20] = {
    (double2)(4.96093182195297203e-02, 1.00494992565881001e-03),
    (double2)(9.98861374537356461e-02, 1.13043797729515654e-02),
    (double2)(1.19642413873215295e-01, 3.72109090657281455e-02),
    (double2)(1.07303138380335270e-01, 7.40387533088455452e-02),
    (double2)(7.40387533088455591e-02, 1.07303138380335270e-01),
    (double2)(3.72109090657281455e-02, 1.19642413873215295e-01),
    (double2)(1.13043797729515654e-02, 9.98861374537356461e-02),
    (double2)(1.00494992565881001e-03, 4.96093182195297203e-02),
    (double2)(2.33701973727144692e-02, 2.17470820541234531e-04),
    (double2)(5.09062540030786881e-02, 2.56340899458084963e-03),
    (double2)(7.08307654423558225e-02, 9.20839882931737824e-03),
    (double2)(8.06228260409332376e-02, 2.09608873205996277e-02),
    (double2)(7.98446115645362331e-02, 3.69016567046410726e-02),
    (double2)(7.00871448952945508e-02, 5.44863780114067942e-02),
    (double2)(5.44863780114068011e-02, 7.00871448952945508e-02),
    (double2)(3.69016567046410726e-02, 7.98446115645362331e-02),
    (double2)(2.09608873205996311e-02, 8.06228260409332376e-02),
    (double2)(9.20839882931737824e-03, 7.08307654423558225e-02),
    (double2)(2.56340899458084659e-03, 5.09062540030786881e-02),
    (double2)(2.17470820541235832e-04, 2.33701973727144692e-02),
};
#define EA_GLD0_S 2.50000000000000000e-01   /* s <= this: 8 nodes from EA_GLD_NODE[0] */
#define EA_GLD0_FIRST 0
#define EA_GLD0_N 8
#define EA_GLD1_S 2.00000000000000000e+00   /* s <= this: 12 nodes from EA_GLD_NODE[8] */
#define EA_GLD1_FIRST 8
#define EA_GLD1_N 12
/* END GENERATED ea_gauss_double */
/* BEGIN GENERATED ea_series_double_ultra (scripts/gen_special_coeffs.py) */
#define EA_SD_ULTRA 3.90625000000000000e-03   /* s <= this: series; terms below 1e-17 of the weight at s = EA_SD_ULTRA dropped */
/* alpha(s) = 1 - e^-s = s + s (s (-1/2 + s/6 - ...)), Taylor, 6 terms, Horner in fma; the leading s is added in the last fma */
#define EA_SERIES_ALPHA_DOUBLE_ULTRA(s, K) fma(s, s * (fma(s, fma(s, fma(s, fma(s, K(-1.38888888888888894e-03), K(8.33333333333333322e-03)), K(-4.16666666666666644e-02)), K(1.66666666666666657e-01)), K(-5.00000000000000000e-01))), s)
VF_INLINE double ea_series_alpha_double_ultra(double s) { return EA_SERIES_ALPHA_DOUBLE_ULTRA(s, ); }
/* D = w_f - w_b = s^2 P_0(s) + delta (P_1(s) + delta (P_2(s) + ...)), exact rational Taylor coefficients; 24 terms */
#define EA_SERIES_D_DOUBLE_ULTRA(s, delta, K) fma(delta, fma(delta, fma(delta, fma(delta, fma(delta, K(-6.01250601250601222e-06), fma(s, fma(s, K(-1.80375180375180375e-05), K(6.61375661375661420e-05)), K(-1.32275132275132284e-04))), fma(s, fma(s, fma(s, K(6.61375661375661420e-05), K(-3.30687830687830669e-04)), K(1.19047619047619058e-03)), K(-2.38095238095238117e-03))), fma(s, fma(s, fma(s, fma(s, K(-1.65343915343915335e-04), K(9.92063492063492008e-04)), K(-4.76190476190476233e-03)), K(1.66666666666666664e-02)), K(-3.33333333333333329e-02))), fma(s, fma(s, fma(s, fma(s, fma(s, K(2.97619047619047646e-04), K(-1.98412698412698402e-03)), K(1.11111111111111115e-02)), K(-5.00000000000000028e-02)), K(1.66666666666666657e-01)), K(-3.33333333333333315e-01))), (s * s) * (fma(s, fma(s, fma(s, fma(s, K(9.92063492063492008e-04), K(-5.55555555555555577e-03)), K(2.50000000000000014e-02)), K(-8.33333333333333287e-02)), K(1.66666666666666657e-01))))
VF_INLINE double ea_series_D_double_ultra(double s, double delta) { return EA_SERIES_D_DOUBLE_ULTRA(s, delta, ); }
/* END GENERATED ea_series_double_ultra */
/* BEGIN GENERATED ea_series_double_thin (scripts/gen_special_coeffs.py) */
#define EA_SD_THIN 3.12500000000000000e-02   /* s <= this: series; terms below 1e-17 of the weight at s = EA_SD_THIN dropped */
/* alpha(s) = 1 - e^-s = s + s (s (-1/2 + s/6 - ...)), Taylor, 8 terms, Horner in fma; the leading s is added in the last fma */
#define EA_SERIES_ALPHA_DOUBLE_THIN(s, K) fma(s, s * (fma(s, fma(s, fma(s, fma(s, fma(s, fma(s, K(-2.48015873015873016e-05), K(1.98412698412698413e-04)), K(-1.38888888888888894e-03)), K(8.33333333333333322e-03)), K(-4.16666666666666644e-02)), K(1.66666666666666657e-01)), K(-5.00000000000000000e-01))), s)
VF_INLINE double ea_series_alpha_double_thin(double s) { return EA_SERIES_ALPHA_DOUBLE_THIN(s, ); }
/* D = w_f - w_b = s^2 P_0(s) + delta (P_1(s) + delta (P_2(s) + ...)), exact rational Taylor coefficients; 40 terms */
#define EA_SERIES_D_DOUBLE_THIN(s, delta, K) fma(delta, fma(delta, fma(delta, fma(delta, fma(delta, fma(delta, fma(delta, K(-7.70834104167437482e-09), fma(s, K(1.15625115625115621e-07), K(-2.31250231250231241e-07))), fma(s, fma(s, fma(s, K(1.54166820833487503e-07), K(-8.09375809375809410e-07)), K(3.00625300625300611e-06)), K(-6.01250601250601222e-06))), fma(s, fma(s, fma(s, fma(s, K(-5.39583872917206274e-07), K(3.50729517396184067e-06)), K(-1.80375180375180375e-05)), K(6.61375661375661420e-05)), K(-1.32275132275132284e-04))), fma(s, fma(s, fma(s, fma(s, fma(s, K(1.40291806958473623e-06), K(-1.05218855218855224e-05)), K(6.61375661375661420e-05)), K(-3.30687830687830669e-04)), K(1.19047619047619058e-03)), K(-2.38095238095238117e-03))), fma(s, fma(s, fma(s, fma(s, fma(s, fma(s, K(-2.80583613916947245e-06), K(2.31481481481481470e-05)), K(-1.65343915343915335e-04)), K(9.92063492063492008e-04)), K(-4.76190476190476233e-03)), K(1.66666666666666664e-02)), K(-3.33333333333333329e-02))), fma(s, fma(s, fma(s, fma(s, fma(s, fma(s, fma(s, K(4.40917107583774212e-06), K(-3.85802469135802461e-05)), K(2.97619047619047646e-04)), K(-1.98412698412698402e-03)), K(1.11111111111111115e-02)), K(-5.00000000000000028e-02)), K(1.66666666666666657e-01)), K(-3.33333333333333315e-01))), (s * s) * (fma(s, fma(s, fma(s, fma(s, fma(s, fma(s, K(1.92901234567901231e-05), K(-1.48809523809523823e-04)), K(9.92063492063492008e-04)), K(-5.55555555555555577e-03)), K(2.50000000000000014e-02)), K(-8.33333333333333287e-02)), K(1.66666666666666657e-01))))
VF_INLINE double ea_series_D_double_thin(double s, double delta) { return EA_SERIES_D_DOUBLE_THIN(s, delta, ); }
/* END GENERATED ea_series_double_thin */
#define EA_NODE EA_GLD_NODE
#define EA_WEIGHT EA_GLD_WEIGHT
#endif

#define EA_SQRTPI_2 R(0.88622692545275801365)   /* sqrt(pi)/2 */


/* 1 - zeta = 1 - exp(-(x_f+x_b)/2) as -expm1: no cancellation for thin pieces (x ~ 1e-12) */
VF_INLINE real ea_alpha(real x_f, real x_b)
{
    return -expm1(-R(0.5) * (x_f + x_b));
}

/* Thin piece (s <= EA_S_POLY and the shorter truncations: the generated ea_series_alpha / ea_series_D of
 * each SUFFIX, float32's and float64's).  In s and delta = (x_b - x_f)/2, phi(u) = s u - delta u(1-u);
 * the series of alpha = w_f + w_b and of D = w_f - w_b (derived in the generator) need 34
 * coefficients in all, against ~50 for w_f and w_b separately at the same truncation
 * (the delta^m terms carry (m!)^2/(2m+1)! and die fast).  w_f, w_b >= alpha/3 here, so
 * (alpha +- D)/2 does not cancel.  Cost: ~40 mul + ~40 add, no transcendental, no table. */
VF_INLINE real2 ea_weights_of(real alpha, real D) { return (real2)(R(0.5) * (alpha + D), R(0.5) * (alpha - D)); }
#define EA_WEIGHTS_SERIES(suffix, x_f, x_b, s) \
    ea_weights_of(ea_series_alpha##suffix(s), ea_series_D##suffix((s), R(0.5) * (x_b) - R(0.5) * (x_f)))

/* Moderate piece: n-point Gauss-Legendre on w_f = int (1-u) phi' e^-phi, w_b = int u phi' e^-phi.
 * phi and phi' are written with non-negative node coefficients (EA_GL_NODE) so neither cancels. */
VF_COLD real2 ea_weights_gauss(real x_f, real x_b, int first, int n)
{
    real wf = R(0.0), wb = R(0.0);
    for (int i = first; i < first + n; ++i) {
        const real4 g = EA_NODE[i];
        const real2 W = EA_WEIGHT[i];
        const real phi = x_f * g.x + x_b * g.y;
        const real e = (x_f * g.z + x_b * g.w) * exp(-phi);   /* phi'(u) e^-phi(u) */
        wf += W.x * e;
        wb += W.y * e;
    }
    return (real2)(wf, wb);
}

/* Thick piece, s > 2: zeta < 0.14 and Psi <= sqrt(pi)/(2 sqrt s) < 0.63 (phi(u) >= s u^2), so
 * 1 - Psi and Psi - zeta lose at most ~2 bits; measured <= 4e-7 relative.
 * tau increasing, a = (x_b - x_f)/2, x0 = x_f/(2 sqrt a), x1 = sqrt a + x0:
 *   Psi = sqrt(pi)/(2 sqrt a) [erfcx(x0) - zeta erfcx(x1)]   (erfcx decreasing: bracket >= (1-zeta) erfcx(x0));
 * tau decreasing, a' = (x_f - x_b)/2, y0 = x_b/(2 sqrt a'), y1 = sqrt a' + y0:
 *   Psi = [F(y1) - zeta F(y0)] / sqrt a';
 * equal: Psi = (1 - zeta)/x.  Nearly equal ends stay accurate: x0, y0 grow like 1/sqrt a and
 * the scaled functions follow their asymptotic tails.  Cost: exp, sqrt, 2 div, 2 special functions. */
VF_COLD real2 ea_weights_closed(real x_f, real x_b, real s)
{
    const real zeta = exp(-s);
    real psi;
    if (x_b > x_f) {
        const real ra = sqrt(R(0.5) * x_b - R(0.5) * x_f);
        const real x0 = (R(0.5) * x_f) / ra;
        psi = EA_SQRTPI_2 * ((sf_erfcx(x0) - zeta * sf_erfcx(ra + x0)) / ra);
    } else if (x_b < x_f) {
        const real ra = sqrt(R(0.5) * x_f - R(0.5) * x_b);
        const real y0 = (R(0.5) * x_b) / ra;
        psi = (sf_dawson(ra + y0) - zeta * sf_dawson(y0)) / ra;
    } else {
        psi = (R(1.0) - zeta) / x_f;
    }
    return (real2)(R(1.0) - psi, psi - zeta);
}

/* (w_f, w_b) for x_f, x_b >= 0 (+inf allowed: the piece is opaque at its front, (1, 0)).
 * Premultiplied colour c_f w_f + c_b w_b, opacity w_f + w_b = 1 - zeta (to ~1 ulp of ea_alpha).
 * Both in [0, 1]; NaN in gives NaN out. */
VF_INLINE real2 ea_weights(real x_f, real x_b)
{
    /* one rounding, and denormals survive; x_f + x_b overflows only past 1.7e38, where inf -> (1, 0) is right */
    const real s = R(0.5) * (x_f + x_b);
    real2 w;
#ifndef VF_DOUBLE
    if (s <= EA_S_ULTRA) w = EA_WEIGHTS_SERIES(_ultra, x_f, x_b, s);      /* the faint pieces most steps are */
    else if (s <= EA_S_THIN) w = EA_WEIGHTS_SERIES(_thin, x_f, x_b, s);   /* the common case of a thin cell */
    else if (s <= EA_S_POLY) w = EA_WEIGHTS_SERIES(, x_f, x_b, s);
    else if (s <= EA_GL0_S) w = ea_weights_gauss(x_f, x_b, EA_GL0_FIRST, EA_GL0_N);
    else if (s <= EA_GL1_S) w = ea_weights_gauss(x_f, x_b, EA_GL1_FIRST, EA_GL1_N);
#else
    if (s <= EA_SD_ULTRA) w = EA_WEIGHTS_SERIES(_double_ultra, x_f, x_b, s);
    else if (s <= EA_SD_THIN) w = EA_WEIGHTS_SERIES(_double_thin, x_f, x_b, s);
    else if (s <= EA_GLD0_S) w = ea_weights_gauss(x_f, x_b, EA_GLD0_FIRST, EA_GLD0_N);
    else if (s <= EA_GLD1_S) w = ea_weights_gauss(x_f, x_b, EA_GLD1_FIRST, EA_GLD1_N);
#endif
    else if (s < VF_INF) w = ea_weights_closed(x_f, x_b, s);
    else return isnan(s) ? (real2)(s, s) : (real2)(R(1.0), R(0.0));
    return clamp(w, R(0.0), R(1.0));
}

/* ---------------------------------------------------------------------------------------
 * The ray's accumulator and the segment integral: a segment (one cell's chord) is split at
 * every transfer-function breakpoint it crosses, so each piece has tau and colour linear in t
 * and takes the closed-form weights above. */

/* ln(1e4): early ray termination once alpha >= 1 - 1e-4 */
#define VF_TAU_STOP R(9.21034037)

typedef struct {
    real3 C;     /* premultiplied colour so far */
    real T;      /* transmittance so far (product of the pieces' zeta) */
    real tau;    /* optical depth so far: alpha = -expm1(-tau) stays exact when faint */
    int steps;    /* cells visited */
    vf_tf_interval iv; /* the TF interval holding the current scalar */
    real4 v;          /* (r, g, b, tau) at the current scalar: the next segment's front value */
#ifdef VF_SHADE
    real2 shade;      /* the current tet's (A, B): lit colour A c + B (vf_shade.h) */
#endif
#ifdef VF_AOV
    real hit;         /* the `hit` AOV: the depth of the first opaque layer (vf_iso.h), +inf while none */
    real hit_off;     /* what turns the walk's depths into the ray's own (perspective walks re-base them) */
#endif
} vf_acc;

/* One piece of length D with tau and colour linear from va to vb: exact (Williams-Max). */
VF_INLINE void acc_piece(vf_acc *a, real D, real4 va, real4 vb)
{
    if (!(D > R(0.0))) return;
    const real xf = D * va.w, xb = D * vb.w;
#ifdef VF_PROFILE_NO_WEIGHTS   /* profiling only (scripts/profile): what the exact weights cost */
    const real2 w = (real2)(R(0.25) * (xf + xb));
#else
    const real2 w = ea_weights(xf, xb);
#endif
    /* T is carried as a product (no exp per piece); its relative rounding, about 6e-8 a
     * piece, stays far below the image tolerance, and alpha comes from the summed depth */
#ifdef VF_SHADE
    a->C += a->T * (a->shade.x * (va.xyz * w.x + vb.xyz * w.y) + a->shade.y * (w.x + w.y));
#else
    a->C += a->T * (va.xyz * w.x + vb.xyz * w.y);
#endif
    a->T *= R(1.0) - (w.x + w.y);
    a->tau += R(0.5) * (xf + xb);
}

/* Integrate one segment (t0, s0) -> (t1, s1), s linear in t, split at every TF
 * breakpoint crossed.  tmin clips perspective rays at the eye. */
VF_INLINE void seg_integrate(const vf_tf *tf, vf_acc *a, real t0, real s0, real t1, real s1, real tmin)
{
    if (t1 <= tmin) {                       /* behind the eye: only keep the interval current */
        tf_seek(tf, &a->iv, s1);
        a->v = tf_at(&a->iv, s1);
        return;
    }
    if (t0 < tmin) {
        s0 = s0 + (s1 - s0) * ((tmin - t0) / (t1 - t0));
        t0 = tmin;
        tf_seek(tf, &a->iv, s0);
        a->v = tf_at(&a->iv, s0);
    }
    real ta = t0;
    real4 va = a->v;
    const real ds = s1 - s0, dt = t1 - t0;
    for (int guard = 0; guard <= tf->K; ++guard) {
        if (tf_holds(&a->iv, s1)) {         /* the rest lies in this interval */
            a->v = tf_at(&a->iv, s1);
            acc_piece(a, t1 - ta, va, a->v);
            return;
        }
        const bool up = s1 >= a->iv.bhi;    /* cross the breakpoint in the direction of travel */
        const real sb = up ? a->iv.bhi : a->iv.blo;
        const real tb = clamp(t0 + dt * ((sb - s0) / ds), ta, t1);
        const real4 vb = tf->v[up ? a->iv.k + 1 : a->iv.k];  /* the breakpoint's own value */
        acc_piece(a, tb - ta, va, vb);
        tf_enter(tf, &a->iv, up ? a->iv.k + 1 : a->iv.k - 1);
        ta = tb; va = vb;
    }
}

#endif
