"""Packets (cl/vf_packet.h): trace_rays walking several rays per work-item, one SIMD lane each.

A lane takes the vector step only where walk_step would run the same operations, and hands every other
step to walk_step itself, so the image must be bitwise the same for every width: these tests compare the
widths with each other (and width 1 is the scalar walk the fidelity tests check against the float64
reference), on the cases that send lanes down each path: rays along grid lines (ray_esign's tie tiers),
transfer-function breakpoints inside segments, step zero-width TF steps, the step bound, thick pieces
(the scalar weights lane by lane), non-convex meshes (several fragments per pixel), perspective frames
(each lane on its own ray frame), under every scheduler that runs the packet walk."""

import types

import numpy as np
import pyopencl as cl
import pytest

import meshgen
from helpers import hex_block
from vfray import tf as tfmod
from vfray.camera import Camera
from vfray.device import Device
from vfray.errors import UsageError
from vfray.frame import BuildTraits
from vfray.mesh import from_arrays
from vfray.pipeline import Pipeline
from vfray.readers.cells import split_hexahedra
from vfray.schedulers import create
from vfray.schedulers.packets import packet_width, trace_defines

WIDTHS = (1, 4, 8, 16)


def _render_widths(pipe, cam, tf, scheduler="ray", aov=False):
    out = {}
    for w in WIDTHS:
        res = pipe.render(cam, tf, create(scheduler, packet=w), aov=aov)
        out[w] = res
    return out


def _assert_same(results, what):
    ref = results[1]
    for w, res in results.items():
        assert np.array_equal(res.image, ref.image, equal_nan=True), (
            f"{what}: packet {w} differs from the scalar walk by {np.nanmax(np.abs(res.image - ref.image)):.3g}")
        for key in ("cell_steps", "lost_rays", "rays"):
            assert res.stats[key] == ref.stats[key], f"{what}: packet {w} {key} {res.stats[key]} != {ref.stats[key]}"
        got = res.stats["scheduler_stats"]["packet"]
        assert got == w, f"{what}: --stats says packet {got}, not {w}"


def _lattice(n=6, seed=3, cube=False):
    pts, hexes = hex_block(n, n, n, seed=seed) if cube else hex_block(n, n - 1, n - 2, seed=seed)
    values = np.sin(3 * pts[:, 0]) + pts[:, 1] * pts[:, 2] / n
    return from_arrays(pts, split_hexahedra(hexes), values)


def _many_knots_tf(lo, hi, k=40, tau=3.0, seed=0):
    """K colour and K extinction knots, with two zero-width steps (inv = 0 in tf_enter)."""
    rng = np.random.default_rng(seed)
    s = np.sort(lo + (hi - lo) * (0.02 + 0.96 * rng.random(k)))
    s[2] = s[1]
    s[k // 2] = s[k // 2 - 1]
    color = np.column_stack([s, rng.random((k, 3))])
    ext = np.column_stack([s, tau * rng.random(k)])
    return tfmod.TransferFunction(color, ext)


@pytest.mark.parametrize("scheduler", ["ray", "tile", "face"])
@pytest.mark.parametrize("view", ["axis", "on-lines", "diagonal", "grazing"])
def test_lattice_views_are_bitwise_the_scalar_walk(dev, view, scheduler):
    """A hex lattice seen along its lines stacks vertices exactly behind one another: ray_esign's ties.
    `on-lines`: a 5^3 lattice and pixel centres at its vertex columns (half-integers from the centre), so
    rays run along its edges and meet vertices exactly (the perturbation's own tiers)."""
    tm = _lattice(5 if view == "on-lines" else 6, cube=view == "on-lines")
    lo, hi = tm.bounds
    c = 0.5 * (lo + hi)
    eye = {"axis": c + [0, 0, 20], "on-lines": c + [0, 0, 20], "diagonal": c + [11, 13, 17],
           "grazing": c + [0.01, 0, 20]}[view]
    size, half = ((32, 32), 16.0) if view == "on-lines" else ((64, 48), 0.6 * float(np.max(hi - lo)))
    cam = Camera(eye=eye, center=c, up=(0, 1, 0), width=size[0], height=size[1], ortho=half)
    tf = _many_knots_tf(*tm.scalar_range)
    _assert_same(_render_widths(Pipeline(tm, dev), cam, tf, scheduler), f"lattice {view}, {scheduler}")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_meshes_and_tfs_are_bitwise_the_scalar_walk(dev, seed):
    rng = np.random.default_rng(seed)
    pts, tets = meshgen.random_delaunay(rng, 60 + 40 * seed)
    tm = from_arrays(pts, tets, rng.random(len(pts)) * 4 - 1)
    tf = tfmod.from_dict(meshgen.random_tf(rng, -1, 3, 6, 9, tau_max=[0.5, 8.0, 60.0][seed]))
    d = rng.normal(size=3)
    c = np.full(3, 0.5)
    cam = Camera(eye=c + 4 * d / np.linalg.norm(d), center=c, up=(0, 0, 1), width=56, height=56, ortho=0.9)
    _assert_same(_render_widths(Pipeline(tm, dev), cam, tf), f"random mesh {seed}")


@pytest.mark.parametrize("scheduler", ["ray", "pixlist", "tile", "face"])
def test_non_convex_meshes_and_aovs_are_bitwise_the_scalar_walk(dev, scheduler):
    """Rays leave and re-enter the mesh (several fragments per pixel); the steps AOV counts each."""
    pts, tets = meshgen.block_with_hole(n=6, nz=3)
    tm = from_arrays(pts, tets, pts[:, 0] + 2 * pts[:, 2])
    c = np.array([0.5, 0.5, 0.5])
    cam = Camera(eye=c + [0.3, -4, 1.2], center=c, up=(0, 0, 1), width=48, height=40, ortho=0.8)
    res = _render_widths(Pipeline(tm, dev), cam, _many_knots_tf(*tm.scalar_range, k=12), scheduler, aov=True)
    _assert_same(res, f"block with a hole, {scheduler}")
    for w, r in res.items():
        for name, aov in r.aovs.items():
            assert np.array_equal(aov, res[1].aovs[name], equal_nan=True), f"AOV {name}, packet {w}"


def test_step_bound_is_bitwise_the_scalar_walk(dev):
    """Lanes at the bound are walk_step's: counted once each, their fragments what they gathered."""
    tm = _lattice(8)
    lo, hi = tm.bounds
    c = 0.5 * (lo + hi)
    cam = Camera(eye=c + [3, 5, 20], center=c, up=(0, 1, 0), width=40, height=40, ortho=0.7 * float(np.max(hi - lo)))
    tf = _many_knots_tf(*tm.scalar_range, k=8, tau=0.05)
    res = _render_widths(Pipeline(tm, dev, max_steps=5), cam, tf)
    assert res[1].stats["lost_detail"]["step_bound"] > 0
    _assert_same(res, "step bound 5")
    for r in res.values():
        assert r.stats["lost_detail"] == res[1].stats["lost_detail"]


@pytest.mark.parametrize("scheduler", ["ray", "tile", "face"])
@pytest.mark.parametrize("where", ["outside", "inside"])
def test_perspective_frames_are_bitwise_the_scalar_walk(dev, scheduler, where):
    """Perspective rays fan out: each lane projects its new vertex on its own frame and takes the exit from
    the face's plane (packet_plane_exit), the weights where the plane does not apply (faces seen obliquely:
    many, with the eye inside the lattice), re-based depths and clip depths per lane."""
    tm = _lattice()
    lo, hi = tm.bounds
    c = 0.5 * (lo + hi)
    eye, fov = (c + [2, 3, 12], 35) if where == "outside" else (c + [0.31, 0.17, 0.23], 100)
    cam = Camera(eye=eye, center=c + [0.0, 0.0, -1.0] if where == "inside" else c, up=(0, 1, 0), width=48,
                 height=48, fov=fov)
    _assert_same(_render_widths(Pipeline(tm, dev), cam, _many_knots_tf(*tm.scalar_range), scheduler),
                 f"perspective, eye {where}, {scheduler}")


@pytest.mark.parametrize("scheduler", ["ray", "tile"])
@pytest.mark.parametrize("fov", [None, 35])
def test_clipped_frames_are_bitwise_the_scalar_walk(dev, scheduler, fov):
    """Clip planes give each ray its own near and far depth: lanes whose segment crosses either are the scalar
    walk's (walk_step cuts it), rays with nothing left write their empty fragment at once."""
    tm = _lattice()
    lo, hi = tm.bounds
    c = 0.5 * (lo + hi)
    kw = {"ortho": 0.6 * float(np.max(hi - lo))} if fov is None else {"fov": fov}
    cam = Camera(eye=c + [2, 3, 12], center=c, up=(0, 1, 0), width=48, height=48, **kw)
    pipe = Pipeline(tm, dev)
    pipe.set_look(np.array([[0.3, -0.2, 1.0, c[2] + 0.4], [-1.0, 0.1, 0.2, -lo[0] - 1.1],
                            [0.0, 0.0, -1.0, -c[2] + 1.3]]))
    res = _render_widths(pipe, cam, _many_knots_tf(*tm.scalar_range), scheduler)
    _assert_same(res, f"clipped, {scheduler}, fov {fov}")
    assert 0 < np.count_nonzero(res[1].image[..., 3]) < np.count_nonzero(
        _render_widths(Pipeline(tm, dev), cam, _many_knots_tf(*tm.scalar_range), scheduler)[1].image[..., 3])


@pytest.mark.parametrize("scheduler", ["ray", "face"])
def test_frames_with_a_surface_are_bitwise_the_scalar_walk(dev, scheduler):
    """An opaque surface inside the volume ends each ray at its pixel's first hit: a far depth per lane."""
    from vfray.surfaces import Surface

    tm = _lattice()
    lo, hi = tm.bounds
    c = 0.5 * (lo + hi)
    quad = c + np.array([[-2.0, -2.0, -0.3], [2.0, -2.0, 0.4], [2.0, 2.0, 0.1], [-2.0, 2.0, -0.5]])
    cam = Camera(eye=c + [2, 3, 12], center=c, up=(0, 1, 0), width=48, height=48, ortho=0.6 * float(np.max(hi - lo)))
    pipe = Pipeline(tm, dev)
    pipe.set_surface(Surface(quad, [[0, 1, 2], [0, 2, 3]]))
    _assert_same(_render_widths(pipe, cam, _many_knots_tf(*tm.scalar_range), scheduler), f"surface, {scheduler}")


def test_packet_width_is_a_choice_of_the_device_and_of_the_build(dev):
    plain = BuildTraits(dev, {})
    assert packet_width(create("ray"), plain) == dev.packet_width()
    assert packet_width(create("ray", packet=4), plain) == 4
    assert packet_width(create("pixlist", packet=16), plain) == 16
    # the packet walk is float32, without the face-buffer cache or cell data: width 1 there; surfaces and clip
    # planes (a far depth per ray) run in packets
    assert packet_width(create("ray", face_cache="hash", packet=8), plain) == 1
    for define in ("VF_DOUBLE", "VF_CELL_DATA"):
        assert packet_width(create("ray", packet=8), BuildTraits(dev, {define: True})) == 1
    for define in ("VF_SURFACE", "VF_CLIP"):
        assert packet_width(create("tile", packet=8), BuildTraits(dev, {define: True})) == 8
    assert trace_defines(create("ray", packet=8), plain) == {"VF_PACKET": 8, "VF_PACKET_RAYS": 32}
    assert trace_defines(create("ray", packet=1), plain) == {}
    gather = {"VF_GATHER_AVX512": True} if dev.packet_gather() else {}
    assert trace_defines(create("ray", packet=16), plain) == {"VF_PACKET": 16, "VF_PACKET_RAYS": 64, **gather}
    # one predicate in vfray.device: a CPU packs rays into its SIMD width, a GPU runs one ray per work-item;
    # the width is the native one (Intel's CPU runtime prefers 1 and has 16 lanes with AVX-512)
    def fake(kind, native, preferred):
        d = types.SimpleNamespace(type=kind, native_vector_width_float=native, preferred_vector_width_float=preferred)
        return Device(d, None, None)

    cpu, gpu = cl.device_type.CPU, cl.device_type.GPU
    assert fake(cpu, 16, 16).packet_width() == 16 and fake(cpu, 16, 1).packet_width() == 16
    assert fake(cpu, 8, 8).packet_width() == 8 and fake(cpu, 8, 1).simd_width() == 8
    assert fake(cpu, 4, 4).packet_width() == 8 and fake(gpu, 16, 16).packet_width() == 1


@pytest.mark.parametrize("bad", [2, 3, 32, -1])
def test_packet_width_outside_the_choices_is_a_usage_error(bad):
    with pytest.raises(UsageError, match="packet"):
        create("ray", packet=bad)


def test_fewer_rays_than_lanes(dev):
    """A packet whose lanes are not all filled: the empty lanes step alongside, reading only tet 0 and
    vertex 0, and the image is the scalar walk's."""
    pts, tets = meshgen.two_tets()
    tm = from_arrays(pts, tets, pts[:, 2])
    c = pts.mean(axis=0)
    cam = Camera(eye=c + [0.1, 0.2, 5], center=c, up=(0, 1, 0), width=5, height=4, ortho=0.6)
    res = _render_widths(Pipeline(tm, dev), cam, _many_knots_tf(*tm.scalar_range, k=8))
    assert 0 < res[1].stats["rays"] < 16
    _assert_same(res, "two tets, a few rays")
