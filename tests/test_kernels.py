"""Kernel routines against NumPy twins of the same name; host/kernel struct layouts."""

from fractions import Fraction

import numpy as np
import pyopencl as cl
import pytest

import reference
from vfray.camera import CAMERA_DTYPE, Camera
from vfray.kernels import build, kernel
from vfray.tf import from_dict

TWINS = __import__("pathlib").Path(__file__).parent / "kernels" / "twins.cl"


@pytest.fixture(scope="module")
def prog(dev):
    return build(dev.context, TWINS)


def _buf(dev, arr):
    return cl.Buffer(dev.context, cl.mem_flags.READ_WRITE | cl.mem_flags.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(arr))


def test_camera_struct_matches_dtype(dev, prog):
    out = np.zeros(7, np.int32)
    b = _buf(dev, out)
    kernel(prog, "camera_layout")(dev.queue, (1,), None, b)
    cl.enqueue_copy(dev.queue, out, b)
    names = ["origin", "right", "up", "forward", "scale", "size"]
    assert out[0] == CAMERA_DTYPE.itemsize
    assert list(out[1:]) == [CAMERA_DTYPE.fields[n][1] for n in names]
    cam = Camera(eye=(1, 2, 3), center=(0, 0, 0), up=(0, 1, 0), width=7, height=5, fov=30)
    s = cam.device_struct()
    f4, i4 = np.zeros((5, 4), np.float32), np.zeros(4, np.int32)
    bf, bi = _buf(dev, f4), _buf(dev, i4)
    kernel(prog, "camera_echo")(dev.queue, (1,), None, _buf(dev, s), bf, bi)
    cl.enqueue_copy(dev.queue, f4, bf)
    cl.enqueue_copy(dev.queue, i4, bi)
    assert np.array_equal(f4, np.stack([s[n][0] for n in names[:5]]))
    assert list(i4) == [7, 5, 0, 0]


def esign_twin(ab):
    """Exact perturbed sign of E(a->b) = a x b with the ray at (eps, eps^2), in rationals."""
    out = []
    for ax, ay, bx, by in ab.astype(np.float64):
        e0 = Fraction(ax) * Fraction(by) - Fraction(ay) * Fraction(bx)
        for v in (e0, Fraction(ay) - Fraction(by), Fraction(bx) - Fraction(ax)):
            if v != 0:
                out.append(1 if v > 0 else -1)
                break
        else:
            out.append(0)
    return np.array(out)


def test_esign_exact(dev, prog):
    rng = np.random.default_rng(3)
    n = 4000
    a = rng.standard_normal((n, 2)).astype(np.float32)
    # b nearly parallel to a (products tie after rounding), exactly parallel, equal, zero, tiny
    t = rng.standard_normal(n).astype(np.float32)
    b = (a * t[:, None]).astype(np.float32)
    b[: n // 4] = rng.standard_normal((n // 4, 2)).astype(np.float32)
    b[n // 4: n // 2] = np.nextafter(b[n // 4: n // 2], np.float32(np.inf))
    b[n // 2: n // 2 + 50] = a[n // 2: n // 2 + 50]
    a[n // 2 + 50: n // 2 + 100] = 0
    a[n // 2 + 100: n // 2 + 150, 1] = b[n // 2 + 100: n // 2 + 150, 1]
    ab = np.concatenate([a, b], axis=1).astype(np.float32)
    sign = np.zeros(n, np.int32)
    bs = _buf(dev, sign)
    kernel(prog, "esign_twin")(dev.queue, (n,), None, _buf(dev, ab), bs)
    cl.enqueue_copy(dev.queue, sign, bs)
    want = esign_twin(ab)
    assert np.array_equal(sign, want), np.flatnonzero(sign != want)[:10]
    # the products tie in float32 for many of these, so the fma path is exercised
    p, q = ab[:, 0] * ab[:, 3], ab[:, 1] * ab[:, 2]
    assert np.count_nonzero((p == q) & (want != 0)) > 100
    # antisymmetry: E(b->a) = -E(a->b), which lets edges skip a canonical orientation
    ba = ab[:, [2, 3, 0, 1]].copy()
    kernel(prog, "esign_twin")(dev.queue, (n,), None, _buf(dev, ba), bs)
    cl.enqueue_copy(dev.queue, sign, bs)
    assert np.array_equal(sign, -want)


@pytest.mark.parametrize("kw", [dict(ortho=1.5), dict(fov=50.0)])
def test_camera_rays_match_reference(dev, prog, kw):
    cam = Camera(eye=(1.0, 2.0, 5.0), center=(0.2, -0.1, 0.3), up=(0, 1, 0.3), width=13, height=9, **kw)
    s = cam.device_struct()
    o, d = np.zeros((9 * 13, 4), np.float32), np.zeros((9 * 13, 4), np.float32)
    bo, bd = _buf(dev, o), _buf(dev, d)
    kernel(prog, "ray_twin")(dev.queue, (13, 9), None, _buf(dev, s), bo, bd)
    cl.enqueue_copy(dev.queue, o, bo)
    cl.enqueue_copy(dev.queue, d, bd)
    ro, rd, _ = reference.camera_rays(cam.eye, cam.center, cam.up, 13, 9, ortho_half_height=cam.ortho, fov_deg=cam.fov)
    assert np.abs(d[:, :3].reshape(9, 13, 3) - rd).max() < 1e-6
    if cam.ortho:  # the device origin plane is moved back along the view: compare the offset from the axis
        f = cam.frame()[0]
        off = o[:, :3].reshape(9, 13, 3) - ro
        assert np.abs(off - (off @ f)[..., None] * f).max() < 1e-5
    else:
        assert np.abs(o[:, :3].reshape(9, 13, 3) - ro).max() < 1e-6


def tf_twin(tfd, s):
    """The TF evaluated independently: each piecewise-linear function clamped at its ends (numpy.interp)."""
    c = np.array(tfd["color"], float)
    e = np.array(tfd["extinction"], float)
    return np.stack([np.interp(s, c[:, 0], c[:, k]) for k in (1, 2, 3)] + [np.interp(s, e[:, 0], e[:, 1])], axis=1)


def test_tf_eval_matches_twin(dev, prog):
    tfd = {"color": [[0.0, 1, 0, 0], [0.5, 0, 1, 0], [0.5, 0, 1, 0], [2.0, 0, 0, 1]],
           "extinction": [[-1.0, 0.0], [0.25, 3.0], [1.5, 0.5]]}
    bs, bv = from_dict(tfd).breakpoints()
    s = np.concatenate([np.linspace(-3, 4, 500), bs, np.nextafter(bs, np.float32(9))]).astype(np.float32)
    out = np.zeros((len(s), 4), np.float32)
    bo = _buf(dev, out)
    kernel(prog, "tf_twin")(dev.queue, (len(s),), None, _buf(dev, bs), _buf(dev, bv), np.int32(len(bs)), _buf(dev, s), bo)
    cl.enqueue_copy(dev.queue, out, bo)
    assert np.abs(out - tf_twin(tfd, s.astype(np.float64))).max() < 2e-6
