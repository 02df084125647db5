"""What each ray sees beyond the mesh and its transfer function: clip planes (`--clip`, `--clip-box`), which cut
every ray's interval exactly to what all of them keep, and the volume's light (`--shade`, cl/vf_shade.h).

A plane (nx, ny, nz, D) keeps the points with nx x + ny y + nz z <= D (ParaView's default side); a box
(x0, y0, z0, x1, y1, z1) is its six planes, keeping its inside.  The kernels cut each ray where it crosses
them (cl/vf_frame.h, frag_limits): the interval kept is exact, and so is the integral over it."""

from __future__ import annotations

import numpy as np

from .errors import UsageError


def check_plane(plane, where: str = "clip") -> tuple:
    """PLANE as four finite floats with a nonzero normal, or a UsageError naming it."""
    try:
        p = tuple(float(v) for v in plane)
    except (TypeError, ValueError):
        raise UsageError(f"{where} must be four numbers (NX, NY, NZ, D)", repr(plane)) from None
    if len(p) != 4 or not np.all(np.isfinite(p)):
        raise UsageError(f"{where} must be four finite numbers (NX, NY, NZ, D)", repr(plane))
    if not any(p[:3]):
        raise UsageError(f"{where}: the plane's normal (NX, NY, NZ) is zero", repr(plane))
    return p


def check_box(box) -> tuple:
    """BOX as six finite floats (x0, y0, z0, x1, y1, z1) with x0 < x1, y0 < y1, z0 < z1, or a UsageError."""
    try:
        b = tuple(float(v) for v in box)
    except (TypeError, ValueError):
        raise UsageError("clip_box must be six numbers (X0, Y0, Z0, X1, Y1, Z1)", repr(box)) from None
    if len(b) != 6 or not np.all(np.isfinite(b)):
        raise UsageError("clip_box must be six finite numbers (X0, Y0, Z0, X1, Y1, Z1)", repr(box))
    if not all(b[k] < b[k + 3] for k in range(3)):
        raise UsageError("clip_box: each lower corner coordinate must lie below the upper one", repr(box))
    return b


def planes_of(clip=(), clip_box=None) -> np.ndarray | None:
    """(n, 4) float64 planes (nx, ny, nz, D) keeping n.p <= D: CLIP's, then CLIP_BOX's six; None for none."""
    planes = [list(p) for p in clip]
    if clip_box is not None:
        lo, hi = np.asarray(clip_box[:3], np.float64), np.asarray(clip_box[3:], np.float64)
        for k in range(3):
            e = np.eye(3)[k]
            planes += [[*(-e), -lo[k]], [*e, hi[k]]]
    return np.asarray(planes, np.float64).reshape(-1, 4) if planes else None


ISO_MAX = 8   # isovalues a frame may have (VF_ISO_MAX, cl/vf_iso.h)


ISO_TOL = 2.0 ** -18   # the isovalues' tie tolerance per unit of the field's magnitude (cl/vf_iso.h)


def iso_table(values, tf, color=None, opacity=None, scale: float = 1.0) -> np.ndarray | None:
    """vf_iso.h's table of the isovalues VALUES, two real4 each: (V, O, tol, 0) and (r, g, b, 0), the colour COLOR
    or the transfer function TF's at V, the opacity OPACITY (default 1), tol ISO_TOL of SCALE (the field's
    magnitude: values within rounding of V count as V); None without any."""
    if not values:
        return None
    v = np.asarray(values, np.float64)
    rgb = np.broadcast_to(np.asarray(color, np.float64), (len(v), 3)) if color is not None else tf.evaluate(v)[:, :3]
    out = np.zeros((len(v), 2, 4))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, :3] = v, 1.0 if opacity is None else float(opacity), rgb
    out[:, 0, 2] = ISO_TOL * max(float(scale), *np.abs(v), np.finfo(np.float64).tiny)
    return out.reshape(-1, 4)


class DeviceTable:
    """A small constant table on the device (the clip planes, one row each; the isovalues, two), uploaded again
    only when it changes; `args` is its VF_FRAG_*_ARGS pair: the table and its count."""

    def __init__(self, host: np.ndarray, buf, n: int):
        self.host, self.buf, self.n = host, buf, n

    @classmethod
    def of(cls, table, pipeline, old: DeviceTable | None = None, rows: int = 2) -> DeviceTable | None:
        """TABLE ((n * ROWS, 4), or None) on PIPELINE's device; OLD kept while it is the same."""
        import pyopencl as cl

        if table is None:
            return None
        if old is not None and np.array_equal(old.host, table):
            return old
        host = np.ascontiguousarray(table, pipeline.precision.dtype)
        buf = cl.Buffer(pipeline.ctx, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=host)
        return cls(np.array(table), buf, len(table) // rows)

    def args(self) -> tuple:
        return self.buf, np.int32(self.n)


def device_planes(planes, shift) -> np.ndarray | None:
    """PLANES ((n, 4) world, keeping n.p <= D; None: none) in the device's centred frame, where the mesh is held
    shifted by SHIFT: n.(p + shift) <= D."""
    if planes is None:
        return None
    out = np.array(planes, np.float64).reshape(-1, 4)
    out[:, 3] -= out[:, :3] @ np.asarray(shift, np.float64)
    return out


def shade_args(shade: dict | None, precision) -> tuple:
    """VF_FRAG_SHADE_ARGS of SHADE (vfray.options.RenderOptions.shade_params; None: none): (ambient, diffuse,
    specular, power), the power as an integer (-1 when it is not one: pow, lane by lane), and the light (its
    unit direction of travel, 1), or zeros for the headlight."""
    import pyopencl.cltypes as ct

    if not shade:
        return ()
    make = ct.make_double4 if precision.double else ct.make_float4
    p = float(shade["specular_power"])
    n = int(p) if p == int(p) and 0 <= p <= 1 << 16 else -1
    light = (0.0, 0.0, 0.0, 0.0)
    if shade["light"] is not None:
        d = np.asarray(shade["light"], np.float64)
        light = (*(d / np.linalg.norm(d)), 1.0)
    return (make(shade["ambient"], shade["diffuse"], shade["specular"], p), np.int32(n), make(*light))


def frag_args(pipeline) -> tuple:
    """The trace kernels' arguments after the surface's (VF_FRAG_CLIP_ARGS, VF_FRAG_SHADE_ARGS, VF_FRAG_ISO_ARGS, in
    cl/vf_frame.h's order) for PIPELINE's clip planes, shading and isovalues (vfray.pipeline.Pipeline.set_look)."""
    clip, iso = pipeline.clip, pipeline.iso
    return (clip.args() if clip else ()) + shade_args(pipeline.shade, pipeline.precision) + (iso.args() if iso else ())
