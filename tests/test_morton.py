"""The memory order (vfray.morton): tets and points renumbered along a Morton curve at preparation, with what
users see (surfaces, orbit digests, cell data, images) in their own numbering."""

import numpy as np
import pytest

import meshgen
import vfray
from helpers import TOL, reference_image
from vfray import morton, walls
from vfray.camera import Camera
from vfray.errors import UsageError
from vfray.mesh import from_arrays
from vfray.orbit import mesh_digest
from vfray.pipeline import render_prepared

TF = {"color": [[0.0, 1.0, 0.3, 0.1], [1.0, 0.1, 0.4, 1.0]], "extinction": [[0.0, 0.5], [1.0, 3.0]]}


def _scrambled(n=6, seed=0):
    """A Kuhn grid with its points and tets in a random order (no locality at all), and a scalar."""
    pts, tets = meshgen.grid_mesh(n, n, n)
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(pts))
    inverse = np.empty_like(perm)
    inverse[perm] = np.arange(len(perm))
    pts, tets = pts[perm], inverse[tets][rng.permutation(len(tets))]
    return pts, tets, np.sin(3 * pts[:, 0]) + pts[:, 1] * pts[:, 2]


def _codes(xyz, bits):
    """Morton codes of XYZ on a 2^BITS lattice over its box, written out bit by bit (the definition)."""
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    q = np.clip((xyz - lo) * ((2**bits - 1) / (hi - lo)), 0, 2**bits - 1).astype(np.int64)
    return sum(((q[:, a] >> k) & 1) << (3 * k + a) for k in range(bits) for a in range(3))


def _spread_of_neighbours(tm):
    """The median distance in tet index between the two tets of an interior face."""
    t = np.repeat(np.arange(len(tm.tets)), 4)
    u = tm.nbr.ravel() >> 2
    return float(np.median(np.abs(t - u)[u >= 0]))


def test_the_order_follows_the_curve_and_keeps_the_mesh():
    pts, tets, s = _scrambled()
    curve, given = from_arrays(pts, tets, s), from_arrays(pts, tets, s, order="input")
    assert given.tet_order is None and given.point_order is None
    n, m = len(curve.points), len(curve.tets)
    assert np.array_equal(np.sort(curve.point_order), np.arange(n))
    assert np.array_equal(np.sort(curve.tet_order), np.arange(m))
    # along the curve: the points' codes never decrease (the lattice the order uses: 21 bits per axis at most,
    # fewer where the point's index needs the room), and face neighbours are near each other in tet index
    bits = min(21, (64 - (n - 1).bit_length()) // 3)
    assert (np.diff(_codes(curve.centred.astype(np.float64), bits)) >= 0).all()
    assert not (np.diff(_codes(given.centred.astype(np.float64), bits)) >= 0).all()   # the input was scrambled
    assert _spread_of_neighbours(curve) * 20 < _spread_of_neighbours(given)
    # the same mesh in the mesh's own numbering: points, tets (local vertex order too), neighbours, boundary
    points, own_tets, cells = curve.in_user_order()
    assert np.array_equal(points, given.points) and np.array_equal(own_tets, given.tets) and cells is None
    own_nbr = np.empty_like(curve.nbr)
    own_nbr[curve.tet_order] = np.where(curve.nbr < 0, -1, curve.user_half_faces(curve.nbr))
    assert np.array_equal(own_nbr, given.nbr)
    assert np.array_equal(np.sort(curve.user_half_faces(curve.boundary)), given.boundary)
    assert np.array_equal(curve.point_ids, given.point_ids[curve.point_order])
    assert curve.counts == given.counts and curve.scalar_range == given.scalar_range
    assert np.array_equal(curve.device_points(curve.user_points(np.arange(n))), np.arange(n))


def test_what_users_see_keeps_their_numbering():
    pts, tets, s = _scrambled(seed=1)
    curve = vfray.Mesh.from_arrays(pts, tets, s)
    given = vfray.Mesh.from_arrays(pts, tets, s, order="input")
    assert mesh_digest(curve.prepared()) == mesh_digest(given.prepared())
    a, b = walls.surface_for(curve), walls.surface_for(given)
    for name in ("vertices", "triangles", "half_faces", "point_ids"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    # a cell array stays the user's, and reaches each tet in the device's order
    cells = np.arange(len(tets), dtype=np.float64) / len(tets)
    cm = vfray.Mesh.from_arrays(pts, tets, cell_scalar=cells)
    tm = cm.prepared()
    assert np.array_equal(cm.cell_scalar, cells)
    assert np.array_equal(tm.cell_scalar, cells[tm.tet_order].astype(np.float32))
    assert np.array_equal(tm.in_user_order()[2], cells.astype(np.float32))
    assert cm.with_scalar(cm.scalar_name).prepared().tet_order is not None
    with pytest.raises(ValueError, match="order must be one of"):
        from_arrays(pts, tets, s, order="hilbert")


def test_both_orders_render_the_reference(dev):
    """The images of the two orders agree with the float64 reference (ties may break differently)."""
    pts, tets, s = _scrambled(seed=2)
    cam = Camera(eye=(2.1, -1.3, 2.7), center=(0.5, 0.5, 0.5), up=(0, 0, 1), width=24, height=20, ortho=0.9)
    tf = vfray.TransferFunction.from_dict(TF)
    for order in morton.ORDERS:
        tm = from_arrays(pts, tets, s, order=order)
        res = render_prepared(tm, cam, tf, "ray", dev)
        assert res.stats["lost_rays"] == 0 and res.image[..., 3].max() > 0.2
        assert float(np.abs(res.image - reference_image(tm, cam, TF)).max()) <= TOL


def test_the_command_line_takes_the_order():
    from vfray.cli import build_parser
    from vfray.scene import MeshSource

    parse = build_parser().parse_args
    assert parse(["render", "m.vtu"]).mesh_order == "morton"
    assert MeshSource("m.vtu").argv() == ["m.vtu"]
    argv = MeshSource("m.vtu", order="input").argv()
    assert argv == ["m.vtu", "--mesh-order", "input"] and parse(["render", *argv]).mesh_order == "input"
    with pytest.raises(UsageError, match="--mesh-order: invalid choice: 'hilbert'"):
        parse(["render", "m.vtu", "--mesh-order", "hilbert"])
