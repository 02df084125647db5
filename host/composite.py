"""The frame's last stage: each pixel's fragments composited front to back (cl/vf_render.cl, `composite`), the
band's image read back and, when the frame asks for them, its AOVs (vfray.image.AOVS)."""

from __future__ import annotations

import time

import numpy as np

from . import kernels


def depth_offset(pipe, camera) -> float:
    """What turns the kernels' depths into the depth AOVs (`depth`, `hit`): perspective rays measure from the
    eye already; orthographic ones from the plane the camera struct moved behind the mesh, so add its distance
    from the eye's plane."""
    if camera.perspective:
        return 0.0
    s = pipe.camera_struct(camera)[0]
    f = np.asarray(s["forward"][:3], np.float64)
    return float((np.asarray(s["origin"][:3], np.float64) + pipe.device_mesh.shift - camera.eye) @ f)


def composite(pipe, launcher, frags, npix: int, stats_buf, aov: bool = False, surf_c=None, surf_t=None):
    """Each pixel's fragments sorted by depth and composited front to back (non-convex meshes); with AOV also
    the first entry's depth, the cell steps per pixel and the first opaque hit. Returns (image, (depth, steps,
    hit) or None)."""
    pool, p = pipe.pool, pipe.precision
    image_buf = pool.pooled("image", p.vec4_bytes * npix)
    out = (pool.pooled("aov_depth", p.real_bytes * npix), pool.pooled("aov_steps", 4 * npix),
           pool.pooled("aov_hit", p.real_bytes * npix)) if aov else ()
    surf = () if surf_c is None else ((surf_c, surf_t) if aov else (surf_c,))   # VF_COMPOSITE_SURF
    launcher.launch("composite", kernels.kernel(pipe.program("vf_render.cl"), "composite"), -(-npix // 64) * 64, 64,
                    np.int32(npix), *frags.args(surface=False), image_buf, stats_buf, *out, *surf)
    pipe.queue.finish()
    return image_buf, (out or None)


def finish(pipe, plan, band):
    """The band's compositing, its image read back, and (with the plan's AOVs) its depth (from the eye, or the
    eye's plane in orthographic frames; +inf where no ray enters), steps, fragments and first opaque hit (the
    same depths; +inf where none): (image, None or a dict of (rows, W) arrays, its seconds compositing and reading
    back)."""
    t0 = time.perf_counter()
    W = plan.camera.width
    npix = W * band.rows
    surf_t = band.scan.frags.surf_t
    image_buf, bufs = composite(pipe, band.launcher, band.scan.frags, npix, plan.stats_buf, plan.aov, band.surf_c,
                                surf_t)
    t1 = time.perf_counter()
    image = np.empty((band.rows, W, 4), pipe.precision.dtype)
    band.launcher.read("readback", image, image_buf)
    if not plan.aov:
        return image, None, (t1 - t0, time.perf_counter() - t1)
    depth, hit = (np.empty((band.rows, W), pipe.precision.dtype) for _ in range(2))
    steps, frags = (np.empty((band.rows, W), np.int32) for _ in range(2))
    for host, buf in ((depth, bufs[0]), (steps, bufs[1]), (hit, bufs[2]), (frags, band.scan.frags.pix_count)):
        band.launcher.read("readback", host, buf)
    off = depth_offset(pipe, plan.camera)
    return image, {"depth": depth + off, "steps": steps.astype(np.uint32), "fragments": frags.astype(np.uint32),
                   "hit": hit + off}, (t1 - t0, time.perf_counter() - t1)
