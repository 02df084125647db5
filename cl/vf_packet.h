/* Packets: VF_PACKET rays walked side by side by one work-item, one SIMD lane each.
 *
 * On PoCL a work-item is one lane of a core's vector unit: the scalar walk (vf_tet.h) leaves the
 * others idle.  Here each field of the walk is a VF_PACKET-wide
 * vector (a struct of arrays) and one step of every lane is computed at once: the three edge
 * functions against the new vertex with every tier of ray_esign (a structured grid seen along its
 * lines stacks vertices exactly behind one another, so its ties are common), the exit selects, the
 * exit face's barycentric depth and scalar, one piece per pass up to each TF breakpoint crossed and
 * then to the exit, and the series tiers of the exact weights.  The memory reads are gathers
 * (AVX-512's where the host chose VF_GATHER_AVX512, else a load per lane).
 *
 * Exactness: a lane takes the vector step only where walk_step would run the same operations in the
 * same order (FP_CONTRACT off; the series literals are one macro text with the scalar code's,
 * vf_integrate.h), so its state is bitwise what the scalar walk computes.  The rest is "slow" and
 * handed to walk_step itself for that one step: the step bound, no exit found, an exit face seen
 * edge-on (walk_exit_bounded), the clip depth, a NaN scalar.  Weights past the series (s > EA_S_POLY)
 * are the scalar ea_weights, lane by lane.  So images are bitwise the same for every packet width
 * (tests/test_packet.py).
 *
 * One walk under every scheduler: an entry kernel hands packet_trace a ray source (its work-item's rays,
 * in the order the scheduler distributes them: a run of ray-list pairs, a tile set's stride, a run of
 * visible faces), and the walk is the same for all.  A walk ends lane by lane: its fragment is written
 * and the lane takes the source's next ray, so lanes stay busy until the work-item's rays run out.
 *
 * Orthographic rays (vf_ray.projected) subtract their (x, y) from vertices projected once per frame
 * (project_vertices); perspective rays project each new vertex on their own frame (ray_project) and take
 * the exit from the face's plane as walk_step does (packet_plane_exit), the weights where it does not
 * apply.  Float32 only, without the face-buffer cache, surfaces or cell data:
 * vfray.schedulers.packets.packet_width builds width 1 for those. */
#ifndef VF_PACKET_H
#define VF_PACKET_H
#pragma OPENCL FP_CONTRACT OFF
#include "vf_frame.h"

#if defined(VF_DOUBLE) || VF_CACHE_SIZE > 0 || defined(VF_CELL_DATA)
#error "VF_PACKET is float32 without the face-buffer cache or cell data (vfray.schedulers.packets)"
#endif
#if VF_PACKET == 4
typedef float4 realP;
typedef int4 intP;
typedef uint4 uintP;
#define as_intP as_int4
#define as_uintP as_uint4
#define as_realP as_float4
#elif VF_PACKET == 8
typedef float8 realP;
typedef int8 intP;
typedef uint8 uintP;
#define as_intP as_int8
#define as_uintP as_uint8
#define as_realP as_float8
#elif VF_PACKET == 16
typedef float16 realP;
typedef int16 intP;
typedef uint16 uintP;
#define as_intP as_int16
#define as_uintP as_uint16
#define as_realP as_float16
#else
#error "VF_PACKET: 4, 8 or 16 lanes"
#endif

#if defined(VF_GATHER_AVX512) && (VF_PACKET != 16 || !defined(__AVX512F__))
#error "VF_GATHER_AVX512: 16 lanes on a compiler targeting AVX-512 (vfray.device.Device.packet_gather)"
#endif

/* The memory reads, one 32-bit word per lane at BASE[IDX]: AVX-512's gather instruction where the host
 * chose it (VF_GATHER_AVX512, vfray.device), else a load per lane.  Indices are in range (callers clamp). */
VF_INLINE uintP packet_gather_u(__global const uint *base, intP idx)
{
#ifdef VF_GATHER_AVX512
    return as_uint16(__builtin_ia32_gathersiv16si((int16)(0), (const __private void *)(size_t)base, idx, (short)-1, 4));
#else
    uintP v;
#pragma unroll
    for (int l = 0; l < VF_PACKET; ++l) v[l] = base[idx[l]];
    return v;
#endif
}

/* ... of floats: the same words, reinterpreted (bitwise) */
VF_INLINE realP packet_gather_f(__global const float *base, intP idx)
{
    return as_realP(packet_gather_u((__global const uint *)base, idx));
}

/* tet T's words (vf_mesh.h) in every lane, all read at once: the step takes its neighbour from them with
 * no memory read on its critical path (T -> exit -> neighbour -> its words -> its new vertex) */
VF_INLINE void packet_tet_words(__global const uint *w, intP T, uintP *words)
{
#pragma unroll
    for (int i = 0; i < VF_TET_WORDS; ++i) words[i] = packet_gather_u(w, T * VF_TET_WORDS + i);
}

/* tet_field (vf_mesh.h) of every lane from its tet's WORDS: the WIDTH-bit field at bit OFFSET (a field
 * never reaches past the tet's last word: the bits beyond it are read as 0) */
VF_INLINE intP packet_tet_field(const uintP *words, intP offset, int width)
{
    const intP word = offset >> 5;
    uintP lo = words[0], hi = VF_TET_WORDS > 1 ? words[1] : (uintP)(0);
#pragma unroll
    for (int i = 1; i < VF_TET_WORDS; ++i) {
        lo = select(lo, words[i], word == i);
        hi = select(hi, i + 1 < VF_TET_WORDS ? words[i + 1] : (uintP)(0), word == i);
    }
    const uintP sh = as_uintP(offset & 31);
    const uintP both = (lo >> sh) | select((uintP)(0), hi << ((uintP)(32) - sh), as_intP(sh) != 0);
    const uint mask = width >= 32 ? 0xffffffffu : (1u << width) - 1u;
    return as_intP(both & mask);
}

/* the series' literals as vectors (EA_SERIES_*(s, K) in vf_integrate.h) */
#define VF_PK(c) ((realP)(c))

/* A packet: walk_step's state (vf_walk) of every lane, one vector per field.  A projected vertex is
 * its (x, y) in the ray's frame, depth z and scalar s (vf_pv); D's is kept as read (PD, the camera
 * frame), its ray-frame x, y are taken each step. */
typedef struct {
    intP live;                                /* -1: the lane holds a walk */
    intP T, A, B, C, D;
    uintP tw[VF_TET_WORDS];                   /* T's packed words (packet_tet_words) */
    realP PDx, PDy, PDz, PDs;
    realP ax, ay, az, as, bx, by, bz, bs, cx, cy, cz, cs;
    realP eAB, eBC, eCA;
    realP t_in, s_in, t_entry;
    realP px, py;                             /* the lane's ray: its (x, y) in the camera frame */
    realP dx_, dy_, dz_, ux, uy, uz, vx, vy, vz, ozx, ozy, ozz;   /* perspective: its d, u, v, oz (vf_ray) */
    realP tmin;                               /* its clip depth (perspective walks re-base it) */
#ifdef VF_FAR
    realP tfar;                               /* its far depth (a surface hit, the clip's end: vf_walk) */
#endif
#ifdef VF_AOV
    realP hit, hit_off;                       /* vf_acc's (a layer's hit: taken by walk_step, lane by lane) */
#endif
#ifdef VF_ISO
    __constant const real4 *iso;              /* the frame's isovalues (vf_iso.h): a lane crossing one is slow */
    int n_iso;
#endif
#ifdef VF_SHADE
    realP slx, sly, slz, shx, shy, shz;       /* its light and half vectors in its frame (vf_walk.sl, sh) */
    real4 sk;                                 /* the frame's (ambient, diffuse, specular, power), its power */
    int sn;                                   /* as an integer (vf_shade.h) */
#endif
    realP wax, way, waz, wbx, wby, wbz, wcx, wcy, wcz;   /* perspective: A, B, C in the world (their planes) */
    realP Cr, Cg, Cb, Tr, tau;                /* vf_acc */
    intP steps;
    intP k;                                   /* vf_tf_interval */
    realP blo, bhi, slo, inv, lo_r, lo_g, lo_b, lo_t, hi_r, hi_g, hi_b, hi_t;
    realP v_r, v_g, v_b, v_t;                 /* vf_acc.v */
    intP q, hf, pix;                          /* its pair, visible face and pixel */
} vf_packet;

/* lane L's walk as walk_step takes it (a projected ray reads only its p; a world ray its eye, from CAM, its
 * d, u, v and oz) */
VF_INLINE void packet_get(const vf_packet *P, int l, __constant const vf_camera *cam, vf_walk *w)
{
    w->ray.projected = !cam_is_perspective(cam);
    w->ray.p = (real2)(P->px[l], P->py[l]);
    w->ray.o = cam->origin.xyz;
    w->ray.d = (real3)(P->dx_[l], P->dy_[l], P->dz_[l]);
    w->ray.u = (real3)(P->ux[l], P->uy[l], P->uz[l]);
    w->ray.v = (real3)(P->vx[l], P->vy[l], P->vz[l]);
    w->ray.oz = (real3)(P->ozx[l], P->ozy[l], P->ozz[l]);
    w->T = P->T[l]; w->A = P->A[l]; w->B = P->B[l]; w->C = P->C[l]; w->D = P->D[l];
    w->PD = (real4)(P->PDx[l], P->PDy[l], P->PDz[l], P->PDs[l]);
    w->pa.x = P->ax[l]; w->pa.y = P->ay[l]; w->pa.z = P->az[l]; w->pa.s = P->as[l];
    w->pb.x = P->bx[l]; w->pb.y = P->by[l]; w->pb.z = P->bz[l]; w->pb.s = P->bs[l];
    w->pc.x = P->cx[l]; w->pc.y = P->cy[l]; w->pc.z = P->cz[l]; w->pc.s = P->cs[l];
    w->eAB = P->eAB[l]; w->eBC = P->eBC[l]; w->eCA = P->eCA[l];
    w->t_in = P->t_in[l]; w->s_in = P->s_in[l]; w->tmin = P->tmin[l]; w->t_entry = P->t_entry[l];
#ifdef VF_FAR
    w->tfar = P->tfar[l];
#endif
#ifdef VF_AOV
    w->acc.hit = P->hit[l]; w->acc.hit_off = P->hit_off[l];
#endif
#ifdef VF_ISO
    w->iso = P->iso; w->n_iso = P->n_iso;
#endif
#ifdef VF_SHADE
    w->sl = (real3)(P->slx[l], P->sly[l], P->slz[l]); w->sh = (real3)(P->shx[l], P->shy[l], P->shz[l]);
    w->sk = P->sk; w->sn = P->sn;
    w->acc.shade = (real2)(R(1.0), R(0.0));   /* walk_step sets it for the step it takes */
#endif
    w->acc.C = (real3)(P->Cr[l], P->Cg[l], P->Cb[l]);
    w->acc.T = P->Tr[l]; w->acc.tau = P->tau[l]; w->acc.steps = P->steps[l];
    w->acc.iv.k = P->k[l]; w->acc.iv.blo = P->blo[l]; w->acc.iv.bhi = P->bhi[l];
    w->acc.iv.slo = P->slo[l]; w->acc.iv.inv = P->inv[l];
    w->acc.iv.vlo = (real4)(P->lo_r[l], P->lo_g[l], P->lo_b[l], P->lo_t[l]);
    w->acc.iv.vhi = (real4)(P->hi_r[l], P->hi_g[l], P->hi_b[l], P->hi_t[l]);
    w->acc.v = (real4)(P->v_r[l], P->v_g[l], P->v_b[l], P->v_t[l]);
}

/* ... and back into lane L (with its tet's words, read from M) */
VF_INLINE void packet_put(vf_packet *P, int l, const vf_walk *w, const vf_mesh *m)
{
    P->live[l] = -1;
    for (int i = 0; i < VF_TET_WORDS; ++i) P->tw[i][l] = m->tets[(size_t)w->T * VF_TET_WORDS + i];
    P->px[l] = w->ray.p.x; P->py[l] = w->ray.p.y;
    P->dx_[l] = w->ray.d.x; P->dy_[l] = w->ray.d.y; P->dz_[l] = w->ray.d.z;
    P->ux[l] = w->ray.u.x; P->uy[l] = w->ray.u.y; P->uz[l] = w->ray.u.z;
    P->vx[l] = w->ray.v.x; P->vy[l] = w->ray.v.y; P->vz[l] = w->ray.v.z;
    P->ozx[l] = w->ray.oz.x; P->ozy[l] = w->ray.oz.y; P->ozz[l] = w->ray.oz.z;
    P->tmin[l] = w->tmin;
#ifdef VF_FAR
    P->tfar[l] = w->tfar;
#endif
#ifdef VF_AOV
    P->hit[l] = w->acc.hit; P->hit_off[l] = w->acc.hit_off;
#endif
#ifdef VF_SHADE
    P->slx[l] = w->sl.x; P->sly[l] = w->sl.y; P->slz[l] = w->sl.z;
    P->shx[l] = w->sh.x; P->shy[l] = w->sh.y; P->shz[l] = w->sh.z;
#endif
    const real4 WA = m->points[w->A], WB = m->points[w->B], WC = m->points[w->C];
    P->wax[l] = WA.x; P->way[l] = WA.y; P->waz[l] = WA.z;
    P->wbx[l] = WB.x; P->wby[l] = WB.y; P->wbz[l] = WB.z;
    P->wcx[l] = WC.x; P->wcy[l] = WC.y; P->wcz[l] = WC.z;
    P->T[l] = w->T; P->A[l] = w->A; P->B[l] = w->B; P->C[l] = w->C; P->D[l] = w->D;
    P->PDx[l] = w->PD.x; P->PDy[l] = w->PD.y; P->PDz[l] = w->PD.z; P->PDs[l] = w->PD.w;
    P->ax[l] = w->pa.x; P->ay[l] = w->pa.y; P->az[l] = w->pa.z; P->as[l] = w->pa.s;
    P->bx[l] = w->pb.x; P->by[l] = w->pb.y; P->bz[l] = w->pb.z; P->bs[l] = w->pb.s;
    P->cx[l] = w->pc.x; P->cy[l] = w->pc.y; P->cz[l] = w->pc.z; P->cs[l] = w->pc.s;
    P->eAB[l] = w->eAB; P->eBC[l] = w->eBC; P->eCA[l] = w->eCA;
    P->t_in[l] = w->t_in; P->s_in[l] = w->s_in; P->t_entry[l] = w->t_entry;
    P->Cr[l] = w->acc.C.x; P->Cg[l] = w->acc.C.y; P->Cb[l] = w->acc.C.z;
    P->Tr[l] = w->acc.T; P->tau[l] = w->acc.tau; P->steps[l] = w->acc.steps;
    P->k[l] = w->acc.iv.k; P->blo[l] = w->acc.iv.blo; P->bhi[l] = w->acc.iv.bhi;
    P->slo[l] = w->acc.iv.slo; P->inv[l] = w->acc.iv.inv;
    P->lo_r[l] = w->acc.iv.vlo.x; P->lo_g[l] = w->acc.iv.vlo.y; P->lo_b[l] = w->acc.iv.vlo.z; P->lo_t[l] = w->acc.iv.vlo.w;
    P->hi_r[l] = w->acc.iv.vhi.x; P->hi_g[l] = w->acc.iv.vhi.y; P->hi_b[l] = w->acc.iv.vhi.z; P->hi_t[l] = w->acc.iv.vhi.w;
    P->v_r[l] = w->acc.v.x; P->v_g[l] = w->acc.v.y; P->v_b[l] = w->acc.v.z; P->v_t[l] = w->acc.v.w;
}

/* one lane's weights past the series (quadrature, closed forms): a call, so the hot loop stays small */
VF_COLD real2 packet_weights_lane(real xf, real xb) { return ea_weights(xf, xb); }

/* ea_weights (vf_integrate.h) of every lane in ON: the three series tiers as vectors (each only when
 * a lane needs it), the quadrature and closed forms lane by lane through the scalar function. */
VF_INLINE void packet_weights(realP xf, realP xb, intP on, realP *wf, realP *wb)
{
    const realP s = 0.5f * (xf + xb);
    const realP delta = 0.5f * xb - 0.5f * xf;
    const intP u = s <= EA_S_ULTRA, th = ~u & (s <= EA_S_THIN), po = ~(u | th) & (s <= EA_S_POLY);
    realP a = (realP)(0.0f), D = (realP)(0.0f);
    if (any(on & u)) { a = select(a, EA_SERIES_ALPHA_ULTRA(s, VF_PK), u); D = select(D, EA_SERIES_D_ULTRA(s, delta, VF_PK), u); }
    if (any(on & th)) { a = select(a, EA_SERIES_ALPHA_THIN(s, VF_PK), th); D = select(D, EA_SERIES_D_THIN(s, delta, VF_PK), th); }
    if (any(on & po)) { a = select(a, EA_SERIES_ALPHA(s, VF_PK), po); D = select(D, EA_SERIES_D(s, delta, VF_PK), po); }
    /* ea_weights_of, then ea_weights' clamp */
    realP f = clamp(0.5f * (a + D), 0.0f, 1.0f), b = clamp(0.5f * (a - D), 0.0f, 1.0f);
    const intP rest = on & ~(u | th | po);
    if (any(rest)) {
        for (int l = 0; l < VF_PACKET; ++l) {
            if (!rest[l]) continue;
            const real2 w = packet_weights_lane(xf[l], xb[l]);
            f[l] = w.x; b[l] = w.y;
        }
    }
    *wf = f; *wb = b;
}

/* ray_esign (vf_camera.h) of every lane, all its tiers: the sign of E(a -> b), a = (ax, ay), b = (bx, by) */
VF_INLINE intP packet_esign(realP ax, realP ay, realP bx, realP by, realP *e)
{
    const intP one = (intP)(1), neg = (intP)(-1), zero = (intP)(0);
    const realP p = ax * by, q = ay * bx;
    *e = p - q;
    const realP ep = fma(ax, by, -p), eq = fma(ay, bx, -q);
    const intP t1 = select(neg, one, p > q), t2 = select(neg, one, ep > eq);
    const intP t3 = select(neg, one, ay > by), t4 = select(neg, one, bx > ax);
    return select(select(select(select(zero, t4, ax != bx), t3, ay != by), t2, ep != eq), t1, p != q);
}

/* face_weights_ok (vf_tet.h) of every lane: the exit face's weights are well conditioned */
VF_INLINE intP packet_weights_ok(realP p0x, realP p0y, realP p1x, realP p1y, realP p2x, realP p2y,
                                 realP l0, realP l1, realP l2)
{
    const realP S = l0 + l1 + l2;
    const realP r = fmax(fmax(fmax(fabs(p0x), fabs(p0y)), fmax(fabs(p1x), fabs(p1y))), fmax(fabs(p2x), fabs(p2y)));
    const intP quick = S > 0x1p-10f * (r * r);
    const realP rx = l0 * p0x + l1 * p1x + l2 * p2x, ry = l0 * p0y + l1 * p1y + l2 * p2y;
    const realP mm = fmax(p0x * p0x + p0y * p0y, fmax(p1x * p1x + p1y * p1y, p2x * p2x + p2y * p2y));
    return quick | ((S > 0.0f) & (rx * rx + ry * ry <= 0x1p-24f * (S * S) * mm));
}

/* acc_piece (vf_integrate.h) of the lanes in MASK: length D, (r, g, b, tau) linear from va to vb */
VF_INLINE void packet_piece(vf_packet *P, intP mask, realP D, realP va_r, realP va_g, realP va_b, realP va_t,
                            realP vb_r, realP vb_g, realP vb_b, realP vb_t, realP SA, realP SB)
{
#ifdef VF_PROFILE_NO_INTEGRATION   /* profiling only (scripts/profile): traversal alone, as walk_step's */
    P->tau = select(P->tau, P->tau + 1e-6f * D, mask);
    return;
#endif
    const intP on = mask & (D > 0.0f);
    if (!any(on)) return;
    const realP xf = D * va_t, xb = D * vb_t;
    realP wf, wb;
#ifdef VF_PROFILE_NO_WEIGHTS   /* profiling only (scripts/profile): what the exact weights cost */
    wf = wb = 0.25f * (xf + xb);
#else
    packet_weights(xf, xb, on, &wf, &wb);
#endif
#ifdef VF_SHADE   /* the lit colour A c + B (vf_shade.h), as acc_piece */
    P->Cr = select(P->Cr, P->Cr + P->Tr * (SA * (va_r * wf + vb_r * wb) + SB * (wf + wb)), on);
    P->Cg = select(P->Cg, P->Cg + P->Tr * (SA * (va_g * wf + vb_g * wb) + SB * (wf + wb)), on);
    P->Cb = select(P->Cb, P->Cb + P->Tr * (SA * (va_b * wf + vb_b * wb) + SB * (wf + wb)), on);
#else
    P->Cr = select(P->Cr, P->Cr + P->Tr * (va_r * wf + vb_r * wb), on);
    P->Cg = select(P->Cg, P->Cg + P->Tr * (va_g * wf + vb_g * wb), on);
    P->Cb = select(P->Cb, P->Cb + P->Tr * (va_b * wf + vb_b * wb), on);
#endif
    P->Tr = select(P->Tr, P->Tr * (1.0f - (wf + wb)), on);
    P->tau = select(P->tau, P->tau + 0.5f * (xf + xb), on);
}

/* tf_enter (vf_tf.h) of interval K in the lanes in MASK */
VF_INLINE void packet_tf_enter(vf_packet *P, const vf_tf *tf, intP mask, intP k)
{
    const int K = tf->K;
    const intP i0 = clamp(k, 0, K - 1), i1 = clamp(k + 1, 0, K - 1);
    __global const float *tv = (__global const float *)tf->v;
    const realP s0 = packet_gather_f(tf->s, i0), s1 = packet_gather_f(tf->s, i1);
    const realP r0 = packet_gather_f(tv, 4 * i0), g0 = packet_gather_f(tv + 1, 4 * i0);
    const realP b0 = packet_gather_f(tv + 2, 4 * i0), t0 = packet_gather_f(tv + 3, 4 * i0);
    const realP r1 = packet_gather_f(tv, 4 * i1), g1 = packet_gather_f(tv + 1, 4 * i1);
    const realP b1 = packet_gather_f(tv + 2, 4 * i1), t1 = packet_gather_f(tv + 3, 4 * i1);
    const intP lo_in = k >= 0, hi_in = k + 1 < K, inner = lo_in & hi_in;
    const realP blo = select((realP)(-VF_INF), s0, lo_in), bhi = select((realP)(VF_INF), s1, hi_in);
    const realP inv = select((realP)(0.0f), select((realP)(0.0f), 1.0f / (bhi - blo), bhi > blo), inner);
    P->k = select(P->k, k, mask);
    P->blo = select(P->blo, blo, mask); P->bhi = select(P->bhi, bhi, mask);
    P->slo = select(P->slo, select((realP)(0.0f), blo, inner), mask); P->inv = select(P->inv, inv, mask);
    /* outside the table both ends are its end value: v[0] below (i0 = 0), v[K-1] above (i0 = K-1) */
    P->lo_r = select(P->lo_r, r0, mask); P->lo_g = select(P->lo_g, g0, mask);
    P->lo_b = select(P->lo_b, b0, mask); P->lo_t = select(P->lo_t, t0, mask);
    P->hi_r = select(P->hi_r, select(r0, r1, inner), mask); P->hi_g = select(P->hi_g, select(g0, g1, inner), mask);
    P->hi_b = select(P->hi_b, select(b0, b1, inner), mask); P->hi_t = select(P->hi_t, select(t0, t1, inner), mask);
}

/* face_plane_exit (vf_cache.h) of every lane on a world ray: the exit face (X, Y, D)'s plane from its
 * vertices in ascending id order (face_params_sorted), evaluated from D relative to the lane's oz; the lanes
 * where it applies (a face of nonzero area, not too oblique).  The vertices' world positions (x, y, z) and
 * scalars (w) come in per vertex (X: xp, xw; Y: yp, yw; D: dp, dw): no memory read. */
VF_INLINE intP packet_plane_exit(intP X, intP Y, intP D, realP xpx, realP xpy, realP xpz, realP xw,
                                 realP ypx, realP ypy, realP ypz, realP yw, realP dpx, realP dpy, realP dpz, realP dw,
                                 const vf_packet *P, realP *t_out, realP *s_out)
{
    /* ascending ids: L < M < H (a tet's ids are distinct) */
    const intP xl = (X < Y) & (X < D), yl = (Y < X) & (Y < D);   /* X or Y is the lowest; else D */
    const intP xh = (X > Y) & (X > D), yh = (Y > X) & (Y > D);   /* ... the highest */
#define VF_SORT3(is_x, is_y, x, y, d) select(select((d), (y), (is_y)), (x), (is_x))
    const realP Lx = VF_SORT3(xl, yl, xpx, ypx, dpx), Ly = VF_SORT3(xl, yl, xpy, ypy, dpy);
    const realP Lz = VF_SORT3(xl, yl, xpz, ypz, dpz), Lw = VF_SORT3(xl, yl, xw, yw, dw);
    const realP Hx = VF_SORT3(xh, yh, xpx, ypx, dpx), Hy = VF_SORT3(xh, yh, xpy, ypy, dpy);
    const realP Hz = VF_SORT3(xh, yh, xpz, ypz, dpz), Hw = VF_SORT3(xh, yh, xw, yw, dw);
    const intP xm = ~(xl | xh), ym = ~(yl | yh);
    const realP Mx = VF_SORT3(xm, ym, xpx, ypx, dpx), My = VF_SORT3(xm, ym, xpy, ypy, dpy);
    const realP Mz = VF_SORT3(xm, ym, xpz, ypz, dpz), Mw = VF_SORT3(xm, ym, xw, yw, dw);
#undef VF_SORT3
    /* face_params: n = e1 x e2 (cam_cross), g = ((sM - sL) e2 x n + (sH - sL) n x e1) / n.n */
    const realP e1x = Mx - Lx, e1y = My - Ly, e1z = Mz - Lz, e2x = Hx - Lx, e2y = Hy - Ly, e2z = Hz - Lz;
    const realP nx = e1y * e2z - e1z * e2y, ny = e1z * e2x - e1x * e2z, nz = e1x * e2y - e1y * e2x;
    const realP nn = nx * nx + ny * ny + nz * nz;
    const realP a1 = Mw - Lw, a2 = Hw - Lw;
    const realP gx = (a1 * (e2y * nz - e2z * ny) + a2 * (ny * e1z - nz * e1y)) / nn;
    const realP gy = (a1 * (e2z * nx - e2x * nz) + a2 * (nz * e1x - nx * e1z)) / nn;
    const realP gz = (a1 * (e2x * ny - e2y * nx) + a2 * (nx * e1y - ny * e1x)) / nn;
    /* face_plane_eval, world rays: t = q.n / n.d, s = s_D + t g.d - q.g, q = D - oz */
    const realP nd = nx * P->dx_ + ny * P->dy_ + nz * P->dz_;
    const realP qx = dpx - P->ozx, qy = dpy - P->ozy, qz = dpz - P->ozz;
    const realP t = (qx * nx + qy * ny + qz * nz) / nd;
    *t_out = t;
    *s_out = dw + t * (gx * P->dx_ + gy * P->dy_ + gz * P->dz_) - (qx * gx + qy * gy + qz * gz);
    return (nn > 0.0f) & (nd * nd > 0x1p-12f * nn);
}

/* One cell step of every live lane that walk_step would take with the operations below; *slow gets
 * the live lanes it cannot take (their state untouched: walk_step takes them), *done the lanes whose
 * walk ended with this step (their accumulator is final). */
VF_INLINE void packet_step(vf_packet *P, const vf_mesh *m, const vf_tf *tf, float tmin_frame, const bool persp,
                           real3 eye, intP *slow, intP *done)
{
    const intP live = P->live;
    intP bad = P->steps >= (intP)(m->max_steps);
    /* D in the ray's frame (ray_project): a projected ray subtracts its (x, y); a world ray (PERSP, a constant
     * at each call site) projects D on its own frame, its depth from oz */
    realP dx, dy, dz;
    if (persp) {
        const realP qx = P->PDx - eye.x, qy = P->PDy - eye.y, qz = P->PDz - eye.z;
        dx = qx * P->ux + qy * P->uy + qz * P->uz;
        dy = qx * P->vx + qy * P->vy + qz * P->vz;
        const realP rx = P->PDx - P->ozx, ry = P->PDy - P->ozy, rz = P->PDz - P->ozz;
        dz = rx * P->dx_ + ry * P->dy_ + rz * P->dz_;
    } else {
        dx = P->PDx - P->px; dy = P->PDy - P->py; dz = P->PDz;
    }
#ifdef VF_FAR
    const realP tmin = P->tmin;   /* each ray's own limits (the clip planes' interval, vf_frame.h) */
#else
    const realP tmin = persp ? P->tmin : (realP)(tmin_frame);
#endif
    /* FindNextFace: D against the entry face's vertices, every tier of ray_esign (a structured grid seen
     * along its lines stacks vertices exactly behind one another: ties are common) */
    realP eDA, eDB, eDC;
    const intP sA = packet_esign(dx, dy, P->ax, P->ay, &eDA), sB = packet_esign(dx, dy, P->bx, P->by, &eDB);
    const intP sC = packet_esign(dx, dy, P->cx, P->cy, &eDC);
    const intP e0 = (sA == 1) & (sB == -1), e1 = (sB == 1) & (sC == -1), e2 = (sC == 1) & (sA == -1);
    bad |= ~(e0 | e1 | e2);
    /* the exit face (X, Y, D) and the vertex opposite it, as walk_step selects them */
    const intP opp = select(select(P->B, P->A, e1), P->C, e0);
    const intP X = select(select(P->C, P->B, e1), P->A, e0);
    const intP Y = select(select(P->A, P->C, e1), P->B, e0);
#define VF_SEL3(a, b, c) select(select((c), (b), e1), (a), e0)
    const realP xx = VF_SEL3(P->ax, P->bx, P->cx), xy = VF_SEL3(P->ay, P->by, P->cy);
    const realP xz = VF_SEL3(P->az, P->bz, P->cz), xs = VF_SEL3(P->as, P->bs, P->cs);
    const realP yx = VF_SEL3(P->bx, P->cx, P->ax), yy = VF_SEL3(P->by, P->cy, P->ay);
    const realP yz = VF_SEL3(P->bz, P->cz, P->az), ys = VF_SEL3(P->bs, P->cs, P->as);
    const realP lA = VF_SEL3(-eDB, -eDC, -eDA), lB = VF_SEL3(eDA, eDB, eDC);
    const realP lD = VF_SEL3(P->eAB, P->eBC, P->eCA);
#undef VF_SEL3
    const intP loc = -((X < opp) + (Y < opp) + (P->D < opp));   /* tet_slot: -1 per true compare */
    intP n;
    {
        const intP v = packet_tet_field(P->tw, VF_TET_VBITS + loc * VF_TET_NBITS, VF_TET_NBITS);
        n = select(v, (intP)(-1), as_uintP(v) == (uintP)(VF_TET_NONE));   /* tet_neighbour */
    }
    /* the exit's depth and scalar from the face's weights (VF_BARY), trusted where face_weights_ok */
    const realP S = lA + lB + lD, iS = 1.0f / S;
    const intP nz = S != 0.0f;
    realP t_out = select((xz + yz + dz) / 3.0f, (lA * xz + lB * yz + lD * dz) * iS, nz);
    realP s_out = select((xs + ys + P->PDs) / 3.0f, (lA * xs + lB * ys + lD * P->PDs) * iS, nz);
    intP weights_ok = packet_weights_ok(xx, xy, yx, yy, dx, dy, lA, lB, lD);
    /* the exit face's X and Y in the world (perspective: the plane's vertices, and the next entry face's) */
    realP wxx = 0.0f, wxy = 0.0f, wxz = 0.0f, wyx = 0.0f, wyy = 0.0f, wyz = 0.0f;
    if (persp) {   /* world rays take the face's plane first (face_plane_exit), on the face (on_face) */
#define VF_SEL3(a, b, c) select(select((c), (b), e1), (a), e0)
        wxx = VF_SEL3(P->wax, P->wbx, P->wcx); wxy = VF_SEL3(P->way, P->wby, P->wcy); wxz = VF_SEL3(P->waz, P->wbz, P->wcz);
        wyx = VF_SEL3(P->wbx, P->wcx, P->wax); wyy = VF_SEL3(P->wby, P->wcy, P->way); wyz = VF_SEL3(P->wbz, P->wcz, P->waz);
#undef VF_SEL3
        realP tp, sp;
        const intP plane = packet_plane_exit(X, Y, P->D, wxx, wxy, wxz, xs, wyx, wyy, wyz, ys,
                                             P->PDx, P->PDy, P->PDz, P->PDs, P, &tp, &sp)
                           & (tp >= fmin(xz, fmin(yz, dz))) & (tp <= fmax(xz, fmax(yz, dz)))
                           & (sp >= fmin(xs, fmin(ys, P->PDs))) & (sp <= fmax(xs, fmax(ys, P->PDs)));
        t_out = select(t_out, tp, plane); s_out = select(s_out, sp, plane);
        weights_ok |= plane;
    }
    bad |= ~weights_ok;
    t_out = fmax(t_out, P->t_in);
    /* the next step's loads (walk_step issues them before the integral too) */
    const intP more = n >= 0;
    uintP nw[VF_TET_WORDS];
    packet_tet_words(m->tets, max(n, 0), nw);
    const intP xo = packet_tet_field(nw, (intP)(0), VF_TET_VBITS);   /* tet_xor */
    const intP Dn = select((intP)(0), xo ^ X ^ Y ^ P->D, more & live);   /* an empty lane reads vertex 0 */
    __global const float *pts = (__global const float *)m->points;
    const realP nx = packet_gather_f(pts, 4 * Dn), ny = packet_gather_f(pts + 1, 4 * Dn);
    const realP nzv = packet_gather_f(pts + 2, 4 * Dn), ns = packet_gather_f(pts + 3, 4 * Dn);
    /* seg_integrate, past the clip depth (else walk_step clips; a NaN scalar: walk_step too) */
    bad |= (t_out <= tmin) | (P->t_in < tmin) | (s_out != s_out);
#ifdef VF_FAR
    bad |= t_out >= P->tfar;   /* the walk ends inside this tet: walk_step cuts the segment there */
#endif
#ifdef VF_ISO
    for (int i = 0; i < P->n_iso; ++i) {   /* a layer on the segment: walk_step composites it (vf_iso.h) */
        const real V = P->iso[2 * i].x - P->iso[2 * i].z;   /* vf_iso.h's "above" */
        bad |= (P->s_in >= V) != (s_out >= V);
    }
#endif
    const intP go = live & ~bad;
    /* One piece per pending lane a pass, as seg_integrate's loop takes them: up to the next breakpoint
     * crossed in the direction of travel, or, once the current interval holds the exit scalar, the last
     * piece to the exit (tf_at there) -- one weights evaluation a pass for both kinds. */
    realP SA = (realP)(1.0f), SB = (realP)(0.0f);   /* the tet's light, shade_terms (vf_shade.h) lane by lane */
#ifdef VF_SHADE
    if (any(go)) {
        realP gx, gy, gz, det;
        VF_SHADE_GRAD(realP, P->ax, P->ay, P->az, P->as, P->bx, P->by, P->bz, P->bs, P->cx, P->cy, P->cz, P->cs,
                      dx, dy, dz, P->PDs, gx, gy, gz, det)
        const realP gg = gx * gx + gy * gy + gz * gz;
        const intP lit = (gg > 0.0f) & (gg < VF_INF) & (det != 0.0f);
        const realP r = sqrt(gg);
        realP nl, nh, sp;
        VF_SHADE_DOTS(gx, gy, gz, P->slx, P->sly, P->slz, P->shx, P->shy, P->shz, r, nl, nh)
        if (P->sn >= 0) {
            VF_SHADE_POWN(realP, nh, P->sn, sp)
        } else {
            for (int l = 0; l < VF_PACKET; ++l) sp[l] = pow(nh[l], P->sk.w);
        }
        SA = select(SA, P->sk.x + P->sk.y * nl, lit);
        SB = select(SB, P->sk.z * sp, lit);
    }
#endif
    realP ta = P->t_in, va_r = P->v_r, va_g = P->v_g, va_b = P->v_b, va_t = P->v_t;
    const realP ds = s_out - P->s_in, dt = t_out - P->t_in;
    __global const float *tv = (__global const float *)tf->v;
    intP pending = go;
    for (int guard = 0; guard <= tf->K && any(pending); ++guard) {
        intP fin = pending & (s_out >= P->blo) & (s_out < P->bhi);
#ifdef VF_PROFILE_NO_INTEGRATION
        fin = pending;
#endif
        const intP cross = pending & ~fin;
        /* the last piece's end: tf_at(s_out) in the current interval */
        const realP w = clamp((s_out - P->slo) * P->inv, 0.0f, 1.0f);
        realP vb_r = P->lo_r + w * (P->hi_r - P->lo_r), vb_g = P->lo_g + w * (P->hi_g - P->lo_g);
        realP vb_b = P->lo_b + w * (P->hi_b - P->lo_b), vb_t = P->lo_t + w * (P->hi_t - P->lo_t);
        realP tb = t_out;
        const intP up = s_out >= P->bhi;
        if (any(cross)) {   /* a crossing piece's end: the breakpoint, with its own value */
            const realP sb = select(P->blo, P->bhi, up);
            tb = select(t_out, clamp(P->t_in + dt * ((sb - P->s_in) / ds), ta, t_out), cross);
            const intP kb = clamp(select(P->k, P->k + 1, up), 0, tf->K - 1);
            vb_r = select(vb_r, packet_gather_f(tv, 4 * kb), cross);
            vb_g = select(vb_g, packet_gather_f(tv + 1, 4 * kb), cross);
            vb_b = select(vb_b, packet_gather_f(tv + 2, 4 * kb), cross);
            vb_t = select(vb_t, packet_gather_f(tv + 3, 4 * kb), cross);
        }
        packet_piece(P, pending, tb - ta, va_r, va_g, va_b, va_t, vb_r, vb_g, vb_b, vb_t, SA, SB);
        if (any(cross)) packet_tf_enter(P, tf, cross, select(P->k - 1, P->k + 1, up));
        /* crossing lanes go on from the breakpoint; finished lanes keep the exit's value for the next step */
        ta = tb;
        va_r = vb_r; va_g = vb_g; va_b = vb_b; va_t = vb_t;
        P->v_r = select(P->v_r, vb_r, fin); P->v_g = select(P->v_g, vb_g, fin);
        P->v_b = select(P->v_b, vb_b, fin); P->v_t = select(P->v_t, vb_t, fin);
        pending &= ~fin;
    }
    P->steps = select(P->steps, P->steps + 1, go);
    *done = go & ((P->tau >= VF_TAU_STOP) | ~more);
    *slow = live & bad;
    /* the exit face becomes the entry face (A, B, C) := (X, Y, D) */
    const intP on_ = go & more;
    P->A = select(P->A, X, on_); P->B = select(P->B, Y, on_); P->C = select(P->C, P->D, on_);
    P->ax = select(P->ax, xx, on_); P->ay = select(P->ay, xy, on_); P->az = select(P->az, xz, on_); P->as = select(P->as, xs, on_);
    P->bx = select(P->bx, yx, on_); P->by = select(P->by, yy, on_); P->bz = select(P->bz, yz, on_); P->bs = select(P->bs, ys, on_);
    P->cx = select(P->cx, dx, on_); P->cy = select(P->cy, dy, on_); P->cz = select(P->cz, dz, on_); P->cs = select(P->cs, P->PDs, on_);
    P->eAB = select(P->eAB, lD, on_); P->eBC = select(P->eBC, lA, on_); P->eCA = select(P->eCA, lB, on_);
    P->t_in = select(P->t_in, t_out, on_); P->s_in = select(P->s_in, s_out, on_);
    if (persp) {
        P->wax = select(P->wax, wxx, on_); P->way = select(P->way, wxy, on_); P->waz = select(P->waz, wxz, on_);
        P->wbx = select(P->wbx, wyx, on_); P->wby = select(P->wby, wyy, on_); P->wbz = select(P->wbz, wyz, on_);
        P->wcx = select(P->wcx, P->PDx, on_); P->wcy = select(P->wcy, P->PDy, on_); P->wcz = select(P->wcz, P->PDz, on_);
    }
    P->T = select(P->T, n, on_);
#pragma unroll
    for (int i = 0; i < VF_TET_WORDS; ++i) P->tw[i] = select(P->tw[i], nw[i], on_);
    P->D = select(P->D, Dn, on_);
    P->PDx = select(P->PDx, nx, on_); P->PDy = select(P->PDy, ny, on_);
    P->PDz = select(P->PDz, nzv, on_); P->PDs = select(P->PDs, ns, on_);
}

/* What a scheduler's entry kernel gives the packet walk (packet_trace below): its ray source, the rays its
 * work-item casts in the order it casts them.  The entry kernel defines struct vf_source and both functions:
 *   source_next  the source's next ray that enters its face, entered into W (walk_enter): its tag (what
 *                source_done books it to), face and pixel in Q (x, y, z); false once none is left.  A call
 *                (VF_COLD): the entry's code stays out of the vector loop's (and its build time);
 *   source_done  a ray of tag TAG has ended after STEPS cell steps (its fragment is written). */
typedef struct vf_source vf_source;
VF_COLD bool source_next(vf_source *src, __constant const vf_camera *cam, const vf_mesh *m, const vf_tf *tf,
                         const vf_frags *fr, __global int *stats, vf_walk *w, int4 *q);
void source_done(vf_source *src, int tag, int steps);

/* For source_next: pixel P's RAY entered into W through face HF (frag_enter); false when nothing of its walk is
 * integrated, its empty fragment then written and booked to TAG */
VF_INLINE bool source_enter(vf_source *src, int tag, __constant const vf_camera *cam, const vf_mesh *m,
                            const vf_tf *tf, const vf_frags *fr, __global int *stats, vf_walk *w, const vf_ray *ray,
                            int p, int hf)
{
    if (frag_enter(w, m, tf, fr, cam, ray, p, hf)) return true;
    frag_write(fr, stats, p, w->t_entry, hf, &w->acc);
    source_done(src, tag, 0);
    return false;
}

/* lane L's ray has ended: its fragment (frag_trace's), and its cell steps to its source */
VF_INLINE void packet_finish(const vf_packet *P, int l, const vf_frags *fr, __global int *stats, vf_source *src)
{
    vf_acc a;
    a.C = (real3)(P->Cr[l], P->Cg[l], P->Cb[l]);
    a.T = P->Tr[l]; a.tau = P->tau[l]; a.steps = P->steps[l];
#ifdef VF_AOV
    a.hit = P->hit[l];
#endif
    frag_write(fr, stats, P->pix[l], P->t_entry[l], P->hf[l], &a);
    source_done(src, P->q[l], a.steps);
}

/* Lane L takes the source's next ray, or is left empty */
VF_INLINE void packet_fill(vf_packet *P, int l, vf_source *src, __constant const vf_camera *cam, const vf_mesh *m,
                           const vf_tf *tf, const vf_frags *fr, __global int *stats)
{
    vf_walk w;
    int4 q;
    if (!source_next(src, cam, m, tf, fr, stats, &w, &q)) { P->live[l] = 0; return; }
    packet_put(P, l, &w, m);
    P->q[l] = q.x; P->hf[l] = q.y; P->pix[l] = q.z;
}

/* Lane L's step as walk_step takes it (the vector step could not: see the top of this file); false once its
 * walk ended.  A call, as source_next: the rare paths stay out of the vector loop's code (and its build time). */
VF_COLD bool packet_slow_step(vf_packet *P, int l, __constant const vf_camera *cam, const vf_mesh *m, const vf_tf *tf,
                              __global int *stats)
{
    vf_walk w;
    packet_get(P, l, cam, &w);
    const bool go = walk_step(&w, m, tf, stats);
    packet_put(P, l, &w, m);
    return go;
}

/* Cast every ray of SRC, VF_PACKET at a time: the walk under every scheduler's packet kernel (the scheduler
 * decides only which rays SRC yields, and in what order).  Each ray's fragment is frag_trace's, bitwise. */
VF_INLINE void packet_trace(vf_source *src, __constant const vf_camera *cam, const vf_mesh *m, const vf_tf *tf,
                            const vf_frags *fr, __global int *stats)
{
    const float tmin = cam->scale.z;
    const bool persp = cam_is_perspective(cam);
    const real3 eye = cam->origin.xyz;
    /* Every lane starts empty.  Each round: lanes whose walk ended write their fragment and take the next
     * ray; then the vector steps run, on a copy held in registers (P, whose lanes the loop indexes, lives in
     * memory: indexed by a variable lane, all of it would), until a lane is slow or done.  Empty lanes hold
     * tet 0 and vertex ids 0, so their (unused) reads stay in range. */
    vf_packet P;
    P.live = P.T = P.A = P.B = P.C = P.D = (intP)(0);
#ifdef VF_SHADE
    P.sk = fr->shade_k; P.sn = fr->shade_n;
#endif
#ifdef VF_ISO
    P.iso = fr->iso; P.n_iso = fr->n_iso;
#endif
    for (int i = 0; i < VF_TET_WORDS; ++i) P.tw[i] = (uintP)(0);
    intP slow = (intP)(0), done = (intP)(-1);
    for (;;) {
        for (int l = 0; l < VF_PACKET; ++l) {
            if (slow[l]) {
                if (packet_slow_step(&P, l, cam, m, tf, stats)) continue;
            } else if (!done[l]) {
                continue;
            }
            if (P.live[l]) packet_finish(&P, l, fr, stats, src);
            packet_fill(&P, l, src, cam, m, tf, fr, stats);
        }
        if (!any(P.live)) break;
        vf_packet R = P;
        /* one loop per projection, each with its step specialised (the branch on persp folds away) */
        if (persp) {
            do {
                packet_step(&R, m, tf, tmin, true, eye, &slow, &done);
            } while (!any(slow | done));
        } else {
            do {
                packet_step(&R, m, tf, tmin, false, eye, &slow, &done);
            } while (!any(slow | done));
        }
        P = R;
    }
}

#endif
