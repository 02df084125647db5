/* The device statistics slots: one int each in the `stats` buffer every kernel that can
 * miss a ray adds to with atomics.  Only counters, never image data: every slot but
 * VF_STAT_REJECTED counts a ray not integrated in full and must stay 0 (seed §4: each ray
 * of a visible set is traced until it leaves the mesh).
 * The host mirrors this header in vfray.stats (a test reads it): change both together. */
#ifndef VF_STATS_H
#define VF_STATS_H
#pragma OPENCL FP_CONTRACT OFF

#define VF_STAT_LOST 0       /* FindNextFace found no exit face (vf_tet.h): must stay 0 */
#define VF_STAT_BOUND 1      /* the ray reached the mesh's step bound (vf_tet.h) */
#define VF_STAT_OVERFLOW 2   /* more fragments than the scan counted (vf_frame.h): must stay 0 */
#define VF_STAT_MISSING 3    /* fragments counted by the scan but never traced (composite): must stay 0 */
#define VF_STAT_REJECTED 4   /* listed rays whose exact entry test failed (host-built lists only) */
#define VF_NSTATS 8          /* slots in the buffer (5..7 spare) */

#endif
