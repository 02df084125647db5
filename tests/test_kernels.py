"""Kernel routines against NumPy twins of the same name; host/kernel struct layouts."""

from fractions import Fraction

import numpy as np
import pyopencl as cl
import pytest

import reference
from vfray.camera import CAMERA_DTYPE, Camera
from vfray.kernels import build, cl_dir, kernel
from vfray.tf import from_dict

TWINS = __import__("pathlib").Path(__file__).parent / "kernels" / "twins.cl"


@pytest.fixture(scope="module")
def prog(dev):
    # the twins include the traversal core, which reads tets in a mesh's packed layout (vfray.layout):
    # any layout builds; these kernels touch no tets
    return build(dev.context, TWINS, {"VF_TET_WORDS": 5, "VF_TET_VBITS": 32, "VF_TET_NBITS": 32})


def _buf(dev, arr):
    return cl.Buffer(dev.context, cl.mem_flags.READ_WRITE | cl.mem_flags.COPY_HOST_PTR,
                     hostbuf=np.ascontiguousarray(arr))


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
    assert list(i4) == [7, 5, 0, 5]   # (W, rows, row0, H): the whole frame is one band
    band = cam.band(2, 3).device_struct()
    assert list(band["size"][0]) == [7, 3, 2, 5]
    assert np.array_equal(band["scale"], s["scale"])  # a band keeps the frame's extents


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


# A TF whose colour repeats a control point with the same value (no step), and one with real steps
# in colour and extinction (a zero-width interval in the merged table, crossed by the walk).
TF_CASES = {
    "repeated": {"color": [[0.0, 1, 0, 0], [0.5, 0, 1, 0], [0.5, 0, 1, 0], [2.0, 0, 0, 1]],
                 "extinction": [[-1.0, 0.0], [0.25, 3.0], [1.5, 0.5]]},
    "steps": {"color": [[0.0, 1, 0, 0], [0.5, 0, 1, 0], [0.5, 1, 1, 1], [2.0, 0, 0, 1]],
              "extinction": [[-1.0, 0.0], [0.25, 3.0], [0.25, 1.0], [1.5, 0.5], [1.5, 2.0]]},
}


@pytest.mark.parametrize("case", sorted(TF_CASES))
def test_tf_matches_host_evaluate(dev, prog, case):
    """The renderer's TF path (tf_locate, tf_enter, tf_at) against the host's evaluator, at and beside every
    breakpoint; and the walk across breakpoints ea_segment does reaches the same interval, bitwise."""
    tf = from_dict(TF_CASES[case])
    bs, bv = tf.breakpoints()
    s = np.concatenate([np.linspace(-3, 4, 500), bs, np.nextafter(bs, np.float32(9)),
                        np.nextafter(bs, np.float32(-9))]).astype(np.float32)
    n = len(s)
    args = (_buf(dev, bs), _buf(dev, bv), np.int32(len(bs)))
    out = np.zeros((n, 4), np.float32)
    bo = _buf(dev, out)
    kernel(prog, "tf_twin")(dev.queue, (n,), None, *args, _buf(dev, s), bo)
    cl.enqueue_copy(dev.queue, out, bo)
    # float32 lerp against float64: measured 1.9e-7 on PoCL (1 ulp of the largest value, 3)
    assert np.abs(out - tf.evaluate(s.astype(np.float64))).max() < 1e-6
    want_k = np.searchsorted(bs, s, side="right") - 1   # tf_locate: s_k <= s < s_{k+1}
    for s_from in (np.roll(s, 7), s[::-1].copy(), np.full(n, -3, np.float32), np.full(n, 4, np.float32)):
        walk, k = np.zeros((n, 4), np.float32), np.zeros(n, np.int32)
        bw, bk = _buf(dev, walk), _buf(dev, k)
        kernel(prog, "tf_walk_twin")(dev.queue, (n,), None, *args, _buf(dev, s_from), _buf(dev, s), bw, bk)
        cl.enqueue_copy(dev.queue, walk, bw)
        cl.enqueue_copy(dev.queue, k, bk)
        assert np.array_equal(k, want_k), s[k != want_k][:10]
        assert np.array_equal(walk.view(np.int32), out.view(np.int32))


@pytest.mark.parametrize("header", sorted(p.name for p in cl_dir().glob("*.h")))
def test_every_header_includes_what_it_uses(dev, header, tmp_path):
    """Each cl/ header builds on its own (vf_packet.h with a width, which it requires): none leans on another
    header having been included before it."""
    source = tmp_path / "alone.cl"
    source.write_text(f'#include "{header}"\n__kernel void alone(__global int *a) {{ a[0] = 1; }}\n')
    defines = {"VF_TET_NBITS": 19, "VF_TET_VBITS": 17, "VF_TET_WORDS": 3}
    if header == "vf_packet.h":
        defines.update(VF_PACKET=4, VF_PACKET_RAYS=16)
    build(dev.context, source, defines)
