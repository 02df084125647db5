/* Tile distribution: VFRay-Cell-Tile (seed §6.4), one work-group per tile set, a run of
 * visible faces grouped by screen tile and cut into sets of similar pixel count. */
#pragma OPENCL FP_CONTRACT OFF
#define VF_CACHE_SHARED   /* with VF_CACHE_SIZE > 0 the work-group shares one face-buffer cache */
#include "vf_frame.h"
#ifdef VF_PACKET
#include "vf_packet.h"
#endif

/* trace_sets: tile sets base_set .. base_set + (global size / L); the group walks its set's
 * faces in order, its work-items striding over each face's box (Algorithm 1 per face).
 *   NDRange  1-D, nsets x L work-items, L = the group size.
 *   Group    one per set, any L.  With VF_CACHE_SIZE > 0 the group shares one cache in
 *            __local memory, kept across the whole set and flushed between sets (§6.4).
 *   Reads    cam, mesh, TF, visible, bbox, set_faces (visible face, first row, end row: big
 *            faces are split by rows), set_start (set s is set_faces[set_start[s] ..
 *            set_start[s + 1])), pix_count, pix_off.
 *   Writes   fragments (pix_fill, frag_*), work_pix and work_steps at set * L + lid (the
 *            host sums them per group), stats, cache_stats (hits, misses). */
#ifndef VF_PACKET
__kernel void trace_sets(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                         __global const int *visible, __global const int4 *bbox,
                         __global const int4 *set_faces, __global const int *set_start, int base_set,
                         VF_FRAG_ARGS, __global int *work_pix, __global int *work_steps, __global int *stats
                         VF_CACHE_KERNEL_PARAMS)
{
    const int set = base_set + get_group_id(0);
    const int lid = get_local_id(0), L = get_local_size(0);
    VF_TRACE_SETUP
    VF_CACHE_OPEN_SHARED(set)   /* flushed: a new set */
    const int W = cam->size.x;
    int pix = 0, steps = 0;
    const int f0 = set_start[set], f1 = set_start[set + 1];
    for (int q = f0; q < f1; ++q) {
        const int4 e = set_faces[q];
        const int v = e.x;
        const int hf = visible[v];
        real4 A, B, C;
        mesh_face_points(&m, hf, &A, &B, &C);
        const int4 box = bbox[v];
        const int bw = box.z - box.x, area = bw * (e.z - e.y);
        for (int k = lid; k < area; k += L) {
            const int i = box.x + k % bw, j = e.y + k / bw;
            const vf_ray ray = cam_ray(cam, i, j);
            if (!ray_enters_face(&ray, A, B, C)) continue;
            ++pix;
            steps += frag_trace(&m, &tf, &fr, cam, &ray, j * W + i, hf, stats VF_CACHE_ARG);
        }
    }
    work_pix[set * L + lid] = pix;
    work_steps[set * L + lid] = steps;
    VF_CACHE_CLOSE
}
#else
/* The packet walk's ray source (vf_packet.h): the work-item's stride (lid, lid + L, ...) over each face's
 * box in its set, face by face, as trace_sets takes them */
struct vf_source {
    __global const int *visible;
    __global const int4 *bbox, *set_faces;
    int q, end;                /* the set's next entry, and its end */
    int hf;                    /* the current face (visible set), its vertices and box row */
    real4 A, B, C;
    int x0, y0, bw, area, k;   /* its box (x0, y0) + bw wide, area pixels; k: the work-item's next */
    int lid, L;
    int pix, steps;            /* the work-item's rays and cell steps */
};

VF_COLD bool source_next(vf_source *s, __constant const vf_camera *cam, const vf_mesh *m, const vf_tf *tf,
                         const vf_frags *fr, __global int *stats, vf_walk *w, int4 *q)
{
    for (;;) {
        if (s->k >= s->area) {   /* the set's next face */
            if (s->q >= s->end) return false;
            const int4 e = s->set_faces[s->q++];
            s->hf = s->visible[e.x];
            mesh_face_points(m, s->hf, &s->A, &s->B, &s->C);
            const int4 box = s->bbox[e.x];
            s->x0 = box.x; s->y0 = e.y; s->bw = box.z - box.x;
            s->area = s->bw * (e.z - e.y);
            s->k = s->lid;
            continue;
        }
        const int k = s->k;
        s->k += s->L;
        const int i = s->x0 + k % s->bw, j = s->y0 + k / s->bw;
        const vf_ray ray = cam_ray(cam, i, j);
        if (!ray_enters_face(&ray, s->A, s->B, s->C)) continue;
        const int p = j * cam->size.x + i;
        if (!source_enter(s, 0, cam, m, tf, fr, stats, w, &ray, p, s->hf)) continue;
        *q = (int4)(0, s->hf, p, 0);
        return true;
    }
}

void source_done(vf_source *s, int tag, int steps) { s->pix++; s->steps += steps; }

/* trace_sets with packets: as above, each work-item's rays VF_PACKET at a time (packet_trace, vf_packet.h),
 * the same fragments, work_pix and work_steps; no face-buffer cache. */
__kernel void trace_sets(__constant const vf_camera *cam, VF_MESH_ARGS, VF_TF_ARGS,
                         __global const int *visible, __global const int4 *bbox,
                         __global const int4 *set_faces, __global const int *set_start, int base_set,
                         VF_FRAG_ARGS, __global int *work_pix, __global int *work_steps, __global int *stats)
{
    const int set = base_set + get_group_id(0);
    const int lid = get_local_id(0), L = get_local_size(0);
    VF_TRACE_SETUP
    vf_source src;
    src.visible = visible; src.bbox = bbox; src.set_faces = set_faces;
    src.q = set_start[set]; src.end = set_start[set + 1];
    src.k = src.area = 0;
    src.lid = lid; src.L = L;
    src.pix = src.steps = 0;
    packet_trace(&src, cam, &m, &tf, &fr, stats);
    work_pix[set * L + lid] = src.pix;
    work_steps[set * L + lid] = src.steps;
}
#endif
