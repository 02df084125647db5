"""Exact at the extremes: positions centred in float64 before the float32 cast, the warning
where float32 cannot hold the cells, and the image of an offset mesh against the float64 reference."""

import meshio
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import meshgen
import reference
from envelope import EPS32, DeviceView, check_image, outside, worst
from helpers import TOL, reference_image
from vfray.camera import Camera
from vfray.cli import main
from vfray.mesh import MIN_EDGE_RATIO, from_arrays
from vfray.pipeline import Pipeline
from vfray.pipeline import render_prepared as render

TF = {"color": [[0.0, 0.2, 0.4, 1.0], [1.0, 1.0, 0.6, 0.1]], "extinction": [[0.0, 0.5], [1.0, 3.0]]}


def _grid(offset, size):
    pts, tets = meshgen.grid_mesh(4, 3, 3)
    p = pts * size + offset
    return p, tets, pts[:, 0] + 0.5 * pts[:, 1] * pts[:, 2]  # the field in the unit grid's coordinates


@pytest.mark.parametrize("offset", [1e4, -3e4])
def test_offset_mesh_keeps_its_cells(dev, offset):
    """A unit grid of 0.25 x 0.33 cells moved 1e4 sizes from the origin: float32 keeps 1e-3 there, so
    rounding before centring (as vfray once did) moved every vertex by up to 5e-4 of the mesh; centred
    in float64 first, the device holds exactly the positions of the same grid at the origin, and the
    image equals the float64 reference of those positions to TOL (and the origin's image bitwise)."""
    p0, tets, s = _grid(0.0, 1.0)
    p1, _, _ = _grid(offset, 1.0)
    m0, m1 = from_arrays(p0, tets, s), from_arrays(p1, tets, s)
    assert m1.positions.dtype == np.float64 and np.array_equal(m1.positions, p1[m1.point_ids])
    np.testing.assert_array_equal(m1.centred, m0.centred)
    # what rounding first would have held: far from the grid's own positions
    rounded_first = (p1.astype(np.float32).astype(np.float64) - m1.shift).astype(np.float32)
    assert np.abs(rounded_first - m0.centred).max() > 1e-4
    cams = [Camera(eye=c + np.array([0.3, -0.4, 2.5]), center=c, up=(0, 1, 0), width=12, height=10, ortho=0.8)
            for c in (m0.shift, m1.shift)]
    img0 = render(m0, cams[0], TF, "tile", dev).image
    img1 = render(m1, cams[1], TF, "tile", dev).image
    assert np.array_equal(img0, img1)
    f, r, u = cams[1].frame()
    ref = reference.render_reference(m1.centred.astype(np.float64), m1.tets, s[m1.point_ids], TF,
                                     eye=cams[1].eye - m1.shift, center=cams[1].center - m1.shift, up=u,
                                     width=12, height=10, ortho_half_height=0.8)
    err = float(np.abs(img1 - ref).max())
    assert err <= TOL, f"offset {offset:g}: {err:.3g} from the float64 reference"


def test_renderer_uploads_the_centred_positions(dev):
    """The device's points are TetMesh.centred (no second rounding in the renderer)."""
    import pyopencl as cl

    p, tets, s = _grid(12345.678, 1e-3)
    mesh = from_arrays(p, tets, s)
    r = Pipeline(mesh, dev)
    got = np.empty((len(mesh.points), 4), np.float32)
    cl.enqueue_copy(r.queue, got, r.device_mesh.points)
    r.queue.finish()
    np.testing.assert_array_equal(got[:, :3], mesh.centred)
    np.testing.assert_array_equal(r.device_mesh.shift, mesh.shift)


def test_small_cells_in_a_big_domain_warn(tmp_path, capsys, device_spec):
    """A 10 m domain with 1 um wall cells (edge ratio 1e-7 of the 5 m extent, below 2^-16): one warning line
    naming the ratio; a 1 mm cell in the same domain (2e-4) gets none."""
    pts, tets = meshgen.grid_mesh(2, 2, 2)
    for wall, warn in ((1e-6, True), (1e-3, False)):
        p = pts * [10.0, 10.0, 10.0]
        p[pts[:, 0] == 0.5, 0] = wall  # the middle layer pulled to the wall: cells `wall` thick
        mesh = from_arrays(p, tets, pts[:, 0])
        ratio = mesh.counts["min_edge_ratio"]
        assert ratio == pytest.approx(wall / 5.0, rel=1e-3)
        assert (ratio < MIN_EDGE_RATIO) == warn and len(mesh.warnings) == int(warn)
        if warn:
            assert "\n" not in mesh.warnings[0] and f"{ratio:.2g}" in mesh.warnings[0]
        path = tmp_path / f"wall{wall:g}.vtu"
        meshio.write(str(path), meshio.Mesh(p, [("tetra", tets)], point_data={"f": pts[:, 0]}))
        code = main(["render", str(path), "-o", str(tmp_path / "o.exr"), "--width", "8", "--height", "8",
                     "--device", device_spec, "--quiet"])
        err = capsys.readouterr().err
        assert code == 0, err
        lines = [ln for ln in err.splitlines() if "float32 positions cannot hold" in ln]
        assert len(lines) == int(warn), err


# ---------------------------------------------------------------------------------------------------------------
# The bound (docs/results.md, Exact at the extremes): for a valid mesh offset at most 1e4 sizes from the origin with its
# smallest edge at least 2^-16 of its extent, the image is within BOUND of the float64 reference rendering of the
# device's float32 positions, whatever the aspect ratio (to 1:1000), size (1e-3 to 1e3), projection, eye distance (to
# ~100 diameters), with no lost rays. On any conformant runtime: OpenCL allows exp, expm1 and sqrt 3 ulp and division
# 2.5 ulp, which move a piece's weights by a few 1e-7 relative (a pixel by a few 1e-6 at most over the 9.2 of depth a
# ray integrates) and a ray's direction by a few ulps, inside the envelope (8 eps x span across the ray). What comes
# near BOUND is float32 depth seen from a far eye, which world rays measure from their entry point
# (test_far_slab_depths_from_the_entry_point).
# ---------------------------------------------------------------------------------------------------------------

BOUND = 2e-4
_BOUND_FAST = settings(max_examples=15, deadline=None, database=None, derandomize=True, print_blob=True,
                       suppress_health_check=list(HealthCheck))
_BOUND_SLOW = settings(_BOUND_FAST, max_examples=600, derandomize=False)

bound_scenes = st.fixed_dictionaries({
    "family": st.sampled_from(["slab", "needle", "wedge", "cube"]),
    "cells": st.tuples(st.integers(1, 4), st.integers(1, 3), st.integers(1, 3)),
    "aspect": st.floats(0.0, 3.0),                 # log10 of the cells' aspect ratio
    "log_size": st.floats(-3.0, 3.0),
    "log_offset": st.one_of(st.none(), st.floats(0.0, 4.0)),   # offset / size
    "rotation": st.integers(0, 2**31 - 1),
    "projection": st.sampled_from(["ortho", "perspective"]),
    "log_distance": st.floats(np.log10(0.3), 2.0),  # eye distance / diameter (below ~0.5: inside)
    "direction": st.integers(0, 2**31 - 1),
    "theta": st.floats(0.1, 3.0),                   # optical depth across the mesh
})


def bound_mesh(p):
    """The family's mesh: a Kuhn grid stretched into a slab (one thin axis), a needle (one long axis), a
    wedge of boundary-layer cells (x -> x^k: the wall cell 10^-aspect of the others' height), or a plain
    block; rotated at random, scaled, offset. Returns (points, tets, scalar in the unit grid's coordinates)."""
    pts, tets = meshgen.grid_mesh(*p["cells"])
    a = 10.0 ** p["aspect"]
    if p["family"] == "slab":
        unit = pts * [1.0 / a, 1.0, 1.0]
    elif p["family"] == "needle":
        unit = pts * [1.0, 1.0 / a, 1.0 / a]
    elif p["family"] == "wedge":
        n = p["cells"][0]
        k = max(1.0, p["aspect"] / max(np.log10(n), 0.3)) if n > 1 else 1.0
        unit = pts.copy()
        unit[:, 0] = pts[:, 0] ** k
        # the layer's cells are 1/n thick at the top, (1/n)^k at the wall
    else:
        unit = pts
    scalar = pts[:, 0] + 0.5 * pts[:, 1] * pts[:, 2] + 0.25 * pts[:, 2]
    rng = np.random.default_rng(p["rotation"])
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    size = 10.0 ** p["log_size"]
    x = (unit - 0.5) @ q.T * size
    if p["log_offset"] is not None:
        d = rng.normal(size=3)
        x += d / np.linalg.norm(d) * size * 10.0 ** p["log_offset"]
    return x, tets, scalar


def bound_camera(p, mesh):
    lo, hi = mesh.bounds
    c = 0.5 * (lo + hi)
    diameter = float(np.linalg.norm(hi - lo))
    rng = np.random.default_rng(p["direction"])
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    up = np.cross(d, rng.normal(size=3))
    if p["projection"] == "ortho":
        return Camera(eye=c + d * diameter, center=c, up=up, width=9, height=7, ortho=0.6 * diameter)
    dist = diameter * 10.0 ** p["log_distance"]
    fov = float(np.degrees(2 * np.arctan(0.6 * diameter / dist)))
    return Camera(eye=c + d * dist, center=c, up=up, width=9, height=7, fov=fov)


def bound_tf(p, mesh):
    """The scene's transfer function: optical depth about theta across the mesh's diagonal."""
    diameter = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    return {"color": [[0.0, 0.1, 0.3, 1.0], [1.0, 1.0, 0.9, 0.2], [1.75, 0.4, 1.0, 0.4]],
            "extinction": [[0.0, p["theta"] / diameter], [1.75, 0.3 * p["theta"] / diameter]]}


def check_bound(p, dev, bound=BOUND):
    x, tets, scalar = bound_mesh(p)
    mesh = from_arrays(x, tets, scalar)
    assert not mesh.warnings, mesh.warnings
    cam = bound_camera(p, mesh)
    tf = bound_tf(p, mesh)
    view = DeviceView(mesh, cam, dev)
    lo, hi, ref = view.reference_envelope(tf, 8 * EPS32 * view.span())
    for name, cache in (("tile", "none"), ("ray", "hash")):
        res = render(mesh, cam, tf, name, dev, face_cache=cache)
        check_image(res.image, name, res.stats)
        assert res.stats["lost_rays"] == 0, res.stats["lost_detail"]
        err, px, where = worst(outside(res.image.astype(np.float64), lo, hi))
        assert err <= bound, (f"{name}/{cache}: {err:.3g} > {bound} outside the float64 reference at {where}: image "
                              f"{res.image[px].tolist()}, reference {ref[px].tolist()}")


@_BOUND_FAST
@given(p=bound_scenes)
def test_bound(dev, p):
    check_bound(p, dev)


@pytest.mark.slow
@_BOUND_SLOW
@given(p=bound_scenes)
def test_bound_long(dev, p):
    check_bound(p, dev)


# A 1:820 slab seen in perspective from 71 diameters, its centre ray crossing it obliquely (a chord of 11 through 0.27).
FAR_SLAB = {"family": "slab", "cells": (1, 1, 2), "aspect": 2.9138951074124133, "log_size": 2.34304380181292,
            "log_offset": None, "rotation": 938722520, "projection": "perspective", "log_distance": 1.8543413529343797,
            "direction": 26148082, "theta": 2.446732929374454}


def test_far_slab_depths_from_the_entry_point(dev):
    """Far perspective rays measure depth from their entry point, face planes from a vertex relative to it
    (cl/vf_cache.h, face_plane_eval). Through frame coordinates measured from the eye, whose rounding
    (eps x 71 diameters) n.u / n.d carries into each exit depth, the centre pixel's alpha came out 0.5 %
    low, 1.9e-4 outside the reference envelope, just inside BOUND: a twentieth of it holds now."""
    check_bound(FAR_SLAB, dev, bound=BOUND / 20)


def test_face_on_slab_entry_from_a_far_eye(dev):
    """A 1 x 730 x 730 slab turned at random, seen along its normal from 2.4 sizes: the centre ray enters
    through a face seen face-on, whose depth range is a point, so on_face holds the plane's t (a length along
    the ray) to the vertices' projections, which a direction a few ulps from unit length parts at 1750 from
    the eye. The entry's weights, on depths re-based on the entry point, keep alpha within BOUND / 10 of the
    reference envelope (taking the entry at depth 0 there left 6.7e-5; plane depths from the eye, 7.1e-5)."""
    pts, tets = meshgen.grid_mesh(2, 2, 2)
    q, _ = np.linalg.qr(np.random.default_rng(11).normal(size=(3, 3)))
    mesh = from_arrays(((pts - 0.5) * [1.0, 730.0, 730.0]) @ q.T, tets, np.zeros(len(pts)))
    c = 0.5 * (mesh.bounds[0] + mesh.bounds[1])
    cam = Camera(eye=c + 2.4 * 730.0 * q[:, 0], center=c, up=q[:, 2], width=9, height=5, fov=24.24)
    tf = {"color": [[0.0, 1.0, 1.0, 1.0]], "extinction": [[0.0, 1.0]]}
    view = DeviceView(mesh, cam, dev)
    lo, hi, ref = view.reference_envelope(tf, 8 * EPS32 * view.span())
    for name, cache in (("tile", "none"), ("ray", "hash")):
        res = render(mesh, cam, tf, name, dev, face_cache=cache)
        check_image(res.image, name, res.stats)
        err, px, where = worst(outside(res.image.astype(np.float64), lo, hi))
        assert err <= BOUND / 10, (f"{name}/{cache}: {err:.3g} outside the reference at {where}: alpha "
                                   f"{res.image[px][3]:.7f}, reference {ref[px][3]:.7f}")


# ---------------------------------------------------------------------------------------------------------------
# The sweep: views of a tetrahedralized grid whose pixel centres fall on its vertices, edges and faces (the
# rays the exact traversal must neither lose nor double), alpha against the box's analytic chord.
# ---------------------------------------------------------------------------------------------------------------

SWEEP_TAU = 0.7
_DIRS = np.array([d for d in np.ndindex(5, 5, 5) if d != (2, 2, 2)], float) - 2.0  # integer vectors in [-2, 2]^3


def sweep_views(n_views, seed=0):
    """Lattice views of the 3 x 3 x 3 grid [0, 3]^3: orthographic along integer directions (axes, face and body
    diagonals, (1, 2, 0), ...) centred on a vertex, edge midpoint or face centre, 7 x 7 or 8 x 6 pixels 1/2 or
    1/4 apart (so the pixel centres of axis views land on vertices and edge midpoints, and those of diagonal
    views on edges and faces), up an integer vector too; every fifth view perspective from a lattice point."""
    rng = np.random.default_rng(seed)
    for k in range(n_views):
        d = _DIRS[rng.integers(len(_DIRS))]
        up = _DIRS[rng.integers(len(_DIRS))]
        while np.linalg.norm(np.cross(d, up)) < 1e-9:
            up = _DIRS[rng.integers(len(_DIRS))]
        centre = rng.integers(0, 7, size=3) / 2.0   # lattice points and midpoints of [0, 3]^3
        w, h = (7, 7) if rng.integers(2) else (8, 6)
        spacing = 0.5 if rng.integers(2) else 0.25
        if k % 5 == 4:
            eye = centre + d / np.linalg.norm(d) * float(rng.integers(6, 12))
            yield Camera(eye=eye, center=centre, up=up, width=w, height=h, fov=float(rng.choice([20.0, 40.0, 60.0])))
        else:
            yield Camera(eye=centre + 8.0 * d, center=centre, up=up, width=w, height=h, ortho=spacing * h / 2)


def box_chords(origins, dirs, tmin, lo, hi):
    """Length of each ray inside the box [lo, hi] (float64 slab test; a ray parallel to a slab is inside it or not)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (lo - origins) / dirs, (hi - origins) / dirs
    inside = (origins >= lo) & (origins <= hi)
    near = np.where(dirs == 0, np.where(inside, -np.inf, np.inf), np.minimum(ta, tb))
    far = np.where(dirs == 0, np.where(inside, np.inf, -np.inf), np.maximum(ta, tb))
    t0, t1 = np.maximum(near.max(axis=-1), tmin), far.min(axis=-1)
    return np.maximum(t1 - t0, 0.0)


def check_sweep(n_views, dev, seed=0):
    pts, tets = meshgen.grid_mesh(3, 3, 3)
    mesh = from_arrays(pts * 3.0, tets, np.zeros(len(pts)))
    tf = {"color": [[0.0, 1.0, 1.0, 1.0]], "extinction": [[0.0, SWEEP_TAU]]}
    view = None
    lo, hi = mesh.centred.min(axis=0).astype(np.float64), mesh.centred.max(axis=0).astype(np.float64)
    worst_err, lost = 0.0, 0
    for k, cam in enumerate(sweep_views(n_views, seed)):
        res = render(mesh, cam, tf, "tile", dev)
        lost += res.stats["lost_rays"]
        if view is None:
            view = DeviceView(mesh, cam, dev)
        view.camera, view.width, view.height = view_camera(mesh, cam, dev), cam.width, cam.height
        origins, dirs, tmin, u, v = view.rays()
        delta = 8 * EPS32 * 20.0
        alphas = np.stack([1 - np.exp(-SWEEP_TAU * box_chords(origins + s * delta * w, dirs, tmin, lo, hi))
                           for s, w in ((0, u), (1, u), (-1, u), (1, v), (-1, v))])
        a = res.image[..., 3].astype(np.float64)
        err = float(np.max(np.maximum(alphas.min(axis=0) - a, 0) + np.maximum(a - alphas.max(axis=0), 0)))
        if err > 1e-5 or res.stats["lost_rays"]:
            j, i = np.unravel_index(int(np.argmax(np.abs(a - alphas[0]))), a.shape)
            raise AssertionError(f"view {k} {cam.describe()}: alpha {a[j, i]:.7f} against {alphas[:, j, i].tolist()} "
                                 f"at (row {j}, col {i}), lost rays {res.stats['lost_rays']} "
                                 f"{res.stats['lost_detail']}")
        worst_err = max(worst_err, err)
    return worst_err, lost


def view_camera(mesh, cam, dev):
    from vfray.pipeline import pipeline_for

    return pipeline_for(mesh, dev).camera_struct(cam)[0]


def test_sweep_lattice_views(dev):
    err, lost = check_sweep(60, dev)
    assert lost == 0 and err <= 1e-5


@pytest.mark.slow
def test_sweep_lattice_views_long(dev):
    """10^4 views: no lost ray, alpha exact to 1e-5."""
    err, lost = check_sweep(10_000, dev, seed=1)
    assert lost == 0 and err <= 1e-5


def test_frame_size_limit(tmp_path, capsys, device_spec):
    """2^31 - 1 pixels are accepted (a camera, no rendering); one more is a one-line error naming the limit,
    before anything is loaded or written."""
    Camera(eye=(0, 0, 1), center=(0, 0, 0), up=(0, 1, 0), width=2**16, height=2**15 - 1, ortho=1.0)
    pts, tets = meshgen.grid_mesh(1, 1, 1)
    path = tmp_path / "cube.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": pts[:, 0]}))
    out = tmp_path / "big.exr"
    code = main(["render", str(path), "--width", str(2**16), "--height", str(2**15), "-o", str(out),
                 "--device", device_spec])
    err = capsys.readouterr().err.strip()
    assert code != 0 and len(err.splitlines()) == 1 and "2^31 - 1" in err, err
    assert not out.exists()


# ---------------------------------------------------------------------------------------------------------------
# Where float32 is not enough: `--precision double`, float64 from the reader to the pixel, within
# DOUBLE_TOL of the float64 reference.
# ---------------------------------------------------------------------------------------------------------------

DOUBLE_TOL = 1e-8
# The wall layer's scalar range [0, 0.5] absorbs strongly (optical depth ~0.2 across 1 um), the bulk faintly.
WALL_TF = {"color": [[0.0, 1.0, 0.2, 0.1], [0.5, 1.0, 0.7, 0.1], [1.0, 0.1, 0.3, 1.0]],
           "extinction": [[0.0, 3e5], [0.5, 1e5], [0.5, 0.05], [1.0, 0.1]]}


def wall_mesh(wall=1e-6):
    """A 10 m box of Kuhn tets whose middle layer is pulled to x = WALL: cells WALL thick on the x = 0 wall,
    scalar 0 -> 0.5 across them (the unit grid's x), 0.5 -> 1 across the other 10 m."""
    pts, tets = meshgen.grid_mesh(2, 2, 2)
    p = pts * 10.0
    p[pts[:, 0] == 0.5, 0] = wall
    return p, tets, pts[:, 0]


def wall_camera(mesh, width=24, height=18):
    lo, hi = mesh.bounds
    c = 0.5 * (lo + hi)
    diameter = float(np.linalg.norm(hi - lo))
    d = np.array([-1.0, 0.5, 0.35]) / np.linalg.norm([-1.0, 0.5, 0.35])   # onto the wall, obliquely
    return Camera(eye=c + d * diameter, center=c, up=(0, 0, 1), width=width, height=height, ortho=0.35 * diameter)


def test_double_holds_micrometre_cells(dev):
    """The 10 m / 1 um case: float32 warns (its positions make the wall cells 5 % thin) and its image is
    off by far more than the float32 bound; float64 warns of nothing, decides orientation in float64,
    and its image is within DOUBLE_TOL of the float64 reference, for a cached and an uncached scheduler."""
    p, tets, s = wall_mesh()
    single, double = from_arrays(p, tets, s), from_arrays(p, tets, s, precision="double")
    assert len(single.warnings) == 1 and "--precision double" in single.warnings[0]
    assert not double.warnings and double.counts["min_edge_ratio"] == pytest.approx(2e-7, rel=1e-6)
    assert double.centred.dtype == np.float64 and double.points.dtype == np.float64
    np.testing.assert_array_equal(double.centred, p[double.point_ids] - double.shift)   # no rounding past float64
    cam = wall_camera(double)
    ref = reference_image(double, cam, WALL_TF, points=double.positions - double.shift)
    assert ref[..., 3].max() > 0.3 and (ref[..., 3] > 0).mean() > 0.3   # the wall layer is in view and shows
    img32 = render(single, cam, WALL_TF, "tile", dev).image
    err32 = float(np.abs(img32 - ref).max())
    assert img32.dtype == np.float32 and err32 > 10 * BOUND, f"float32 only {err32:.3g} from the reference"
    for name, cache in (("tile", "none"), ("ray", "hash")):
        res = render(double, cam, WALL_TF, name, dev, face_cache=cache)
        assert res.image.dtype == np.float64
        assert res.stats["lost_rays"] == 0, res.stats["lost_detail"]
        err = float(np.abs(res.image - ref).max())
        assert err <= DOUBLE_TOL, f"{name}/{cache}: {err:.3g} from the float64 reference (float32: {err32:.3g})"


def test_precision_double_on_the_command_line(tmp_path, capsys, device_spec):
    """`--precision double` renders the 1 um case with no warning and says so in --stats and the EXR; the
    default warns in one line naming the option."""
    import json

    from vfray import output

    p, tets, s = wall_mesh()
    path = tmp_path / "wall.vtu"
    meshio.write(str(path), meshio.Mesh(p, [("tetra", tets)], point_data={"f": s}))
    for prec, warn in (("double", False), (None, True)):
        out, st = tmp_path / f"{prec}.exr", tmp_path / f"{prec}.json"
        argv = ["render", str(path), "-o", str(out), "--stats", str(st), "--width", "8", "--height", "8",
                "--device", device_spec, "--quiet"] + (["--precision", prec] if prec else [])
        code = main(argv)
        err = capsys.readouterr().err
        assert code == 0, err
        lines = [ln for ln in err.splitlines() if "warning" in ln]
        assert len(lines) == int(warn) and (not warn or "--precision double" in lines[0]), err
        stats = json.loads(st.read_text())
        assert stats["precision"] == (prec or "single") and stats["lost_rays"] == 0
        assert output.read_exr(out).shape == (8, 8, 4)


def test_double_needs_fp64_naming_the_device():
    """A device without cl_khr_fp64: one error naming it and what is missing (none is at hand to render on)."""
    import types

    from vfray import precision
    from vfray.errors import DeviceError

    gpu = types.SimpleNamespace(name="Some GPU 9000", has_fp64=False)
    with pytest.raises(DeviceError) as e:
        precision.get("double").check(gpu)
    assert "cl_khr_fp64" in str(e.value) and "Some GPU 9000" in str(e.value) and "\n" not in str(e.value)
    precision.get("single").check(gpu)   # float32 needs nothing
    with pytest.raises(Exception, match="single or double"):
        precision.get("quad")


_DOUBLE_FAST = settings(_BOUND_FAST, max_examples=6)
_DOUBLE_SLOW = settings(_BOUND_FAST, max_examples=200, derandomize=False)


def check_bound_double(p, dev):
    """The bound's scenes in float64: within DOUBLE_TOL of the float64 reference of the same positions."""
    x, tets, scalar = bound_mesh(p)
    mesh = from_arrays(x, tets, scalar, precision="double")
    cam = bound_camera(p, mesh)
    tf = bound_tf(p, mesh)
    ref = reference_image(mesh, cam, tf, points=mesh.positions - mesh.shift)
    res = render(mesh, cam, tf, "tile", dev)
    assert res.stats["lost_rays"] == 0, res.stats["lost_detail"]
    err = float(np.abs(res.image - ref).max())
    assert err <= DOUBLE_TOL, f"{err:.3g} from the float64 reference"


@_DOUBLE_FAST
@given(p=bound_scenes)
def test_bound_double(dev, p):
    check_bound_double(p, dev)


@pytest.mark.slow
@_DOUBLE_SLOW
@given(p=bound_scenes)
def test_bound_double_long(dev, p):
    check_bound_double(p, dev)
