"""Checks of the float64 reference renderer itself: closed forms against mpmath, scenes against analytic answers
and against direct quadrature of the emission-absorption integral (independent of vfray)."""

import itertools
import pathlib
import sys

import mpmath
import numpy as np
import pytest
import scipy.integrate
import scipy.optimize
import scipy.spatial
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # tests/ is not a package: any --import-mode
import meshgen  # noqa: E402
import reference  # noqa: E402

# ---------------------------------------------------------------------------------------------------------------
# ea_piece against mpmath
# ---------------------------------------------------------------------------------------------------------------

# Optical-depth coefficients a = D tau_f, b = D tau_b: zero, tiny (closed form cancels), around the switch from
# Gauss-Legendre to the closed form (5), large (asymptotic regime of erfcx and Dawson).
_DEPTHS = [0.0, 1e-12, 1e-8, 1e-3, 1.0, 4.99, 5.01, 10.0, 1e3, 1e4]


def _ea_mpmath(a, b):
    """(w_f, w_b, zeta) from the definition, Psi = int_0^1 exp(-a u - (b - a) u^2 / 2) du, by tanh-sinh at 40 digits."""
    with mpmath.workdps(40):
        a, b = mpmath.mpf(a), mpmath.mpf(b)
        # Split where exp(-a u) falls off so the quadrature resolves the boundary layer at u = 0.
        pts, x = [mpmath.mpf(0)], 1 / max(a, b, mpmath.mpf(1))
        while x < 1:
            pts.append(x)
            x *= 8
        pts.append(mpmath.mpf(1))
        psi = mpmath.quad(lambda u: mpmath.exp(-(a * u + (b - a) * u * u / 2)), pts)
        zeta = mpmath.exp(-(a + b) / 2)
        return float(1 - psi), float(psi - zeta), float(zeta)


def _assert_ea_close(D, tau_f, tau_b, rel=1e-12):
    got = reference.ea_piece(D, tau_f, tau_b)
    want = _ea_mpmath(D * tau_f, D * tau_b)
    for name, g, w in zip(("w_f", "w_b", "zeta"), got, want):
        # relative, with an absolute floor only for values that underflow in float64
        assert abs(g - w) <= rel * abs(w) + 1e-300, f"{name}(D={D}, tau_f={tau_f}, tau_b={tau_b}) = {g!r}, mpmath {w!r}"


@pytest.mark.parametrize("a", _DEPTHS)
def test_ea_piece_matches_mpmath_grid(a):
    for b in _DEPTHS:
        _assert_ea_close(1.0, a, b)


@pytest.mark.parametrize("a", [1e-8, 1.0, 4.999, 5.001, 37.0, 1e3, 1e4])
def test_ea_piece_nearly_equal_extinction(a):
    # the erfcx / Dawson forms divide by sqrt(|b - a|): the equal-tau limit must be continuous
    for rel in (0.0, 1e-15, 1e-13, 1e-9, 1e-5, -1e-15, -1e-13, -1e-9, -1e-5):
        _assert_ea_close(1.0, a, a * (1.0 + rel))


def test_ea_piece_depends_on_D_tau_only_and_broadcasts():
    D = np.array([0.5, 2.0, 40.0])
    w_f, w_b, zeta = reference.ea_piece(D[:, None], np.array([[0.3, 2.0]]), 1.7)
    assert w_f.shape == (3, 2)
    for i, j in itertools.product(range(3), range(2)):
        want = _ea_mpmath(D[i] * [0.3, 2.0][j], D[i] * 1.7)
        np.testing.assert_allclose([w_f[i, j], w_b[i, j], zeta[i, j]], want, rtol=1e-12)
    # constant colour c: the piece colour is c * (1 - zeta), the optical model's alpha
    np.testing.assert_allclose(w_f + w_b, -np.expm1(-0.5 * D[:, None] * (np.array([[0.3, 2.0]]) + 1.7)), rtol=1e-14)


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(st.floats(-12, 4.5), st.floats(-12, 4.5), st.sampled_from(["both", "front0", "back0"]))
def test_ea_piece_matches_mpmath_random(la, lb, zero):
    a = 0.0 if zero == "front0" else 10.0 ** la
    b = 0.0 if zero == "back0" else 10.0 ** lb
    _assert_ea_close(1.0, a, b)


def test_ea_piece_rejects_negative_extinction():
    with pytest.raises(ValueError):
        reference.ea_piece(1.0, -0.1, 1.0)


# ---------------------------------------------------------------------------------------------------------------
# Direct quadrature of the optical model (independent of the reference's clipping, splitting and closed forms)
# ---------------------------------------------------------------------------------------------------------------

def _tf_eval(tf):
    """tau(s), c(s) by np.interp (TFs in these tests have no repeated control points)."""
    cs = np.array(tf["color"], dtype=float)
    es = np.array(tf["extinction"], dtype=float)

    def tau(s):
        return float(np.interp(s, es[:, 0], es[:, 1]))

    def color(s):
        return np.array([np.interp(s, cs[:, 0], cs[:, k]) for k in (1, 2, 3)])

    knots = np.unique(np.concatenate([cs[:, 0], es[:, 0]]))
    return tau, color, knots


def _quad_ea(pieces, tau_t, color_t):
    """C = int c tau T dt and the optical depth by adaptive quadrature, over smooth pieces [(t_a, t_b)] in ray order.

    T(t) is exp(-(depth before the piece + int_{t_a}^t tau)), with the inner integral also by quad.
    """
    C = np.zeros(3)
    depth = 0.0
    for ta, tb in pieces:
        if tb <= ta:
            continue

        def integrand(t, ta=ta, before=depth):
            inner = scipy.integrate.quad(tau_t, ta, t, epsabs=0.0, epsrel=1e-13)[0] if t > ta else 0.0
            return color_t(t) * tau_t(t) * np.exp(-(before + inner))

        C += scipy.integrate.quad_vec(integrand, ta, tb, epsabs=1e-15, epsrel=1e-13, norm="max")[0]
        depth += scipy.integrate.quad(tau_t, ta, tb, epsabs=0.0, epsrel=1e-13)[0]
    return C, depth


def _split_at_knots(ta, tb, s_of_t, knots):
    """Sub-intervals of [ta, tb] between the t where s(t) crosses a TF knot (found by root finding)."""
    cuts = [ta, tb]
    sa, sb = s_of_t(ta), s_of_t(tb)
    for k in knots:
        if (sa - k) * (sb - k) < 0:
            cuts.append(scipy.optimize.brentq(lambda t: s_of_t(t) - k, ta, tb, xtol=1e-15, rtol=1e-15))
    cuts.sort()
    return list(zip(cuts[:-1], cuts[1:]))


def _bary(P, x):
    """Barycentric coordinates of x in the tet with vertex rows P, by solving the 4x4 affine system."""
    return np.linalg.solve(np.vstack([P.T, np.ones(4)]), np.append(x, 1.0))


def _quad_ray(points, tets, scalar, tf, o, d, tmin=-np.inf):
    """RGBA of one ray by quadrature: intervals from barycentric coordinates (affine in t), s(x) = bary(x) . s."""
    tau, color, knots = _tf_eval(tf)
    spans = []
    for tet in tets:
        P = points[tet]
        l0, l1 = _bary(P, o), _bary(P, o + d)
        lo, hi = tmin, np.inf
        for k in range(4):
            dl = l1[k] - l0[k]
            if dl > 0:
                lo = max(lo, -l0[k] / dl)
            elif dl < 0:
                hi = min(hi, -l0[k] / dl)
            elif l0[k] < 0:
                lo, hi = 1.0, 0.0
        if hi > lo + 1e-12:
            spans.append((lo, hi, tet))
    spans.sort(key=lambda x: x[0])
    C, depth = np.zeros(3), 0.0
    for lo, hi, tet in spans:
        P, sv = points[tet], scalar[tet]

        def s_of_t(t, P=P, sv=sv):
            return float(_bary(P, o + t * d) @ sv)

        c, dd = _quad_ea(_split_at_knots(lo, hi, s_of_t, knots), lambda t: tau(s_of_t(t)), lambda t: color(s_of_t(t)))
        C += np.exp(-depth) * c
        depth += dd
    return np.append(C, -np.expm1(-depth))


@pytest.mark.parametrize("seed", range(6))
def test_integrate_segment_matches_quadrature(seed):
    rng = np.random.default_rng(seed)
    tf = meshgen.random_tf(rng, 0.0, 1.0, n_color=4, n_ext=5, tau_max=3.0)
    tau, color, knots = _tf_eval(tf)
    cases = [(0.2, 1.1, 0.0, 1.0),       # crosses every knot upwards
             (-0.3, 0.9, 0.95, 0.02),    # downwards
             (0.0, 0.7, 0.4, 0.4),       # constant scalar
             (1.0, 1.5, -0.5, -0.1),     # below the first knot: clamped
             (0.0, 0.0, 0.1, 0.9)]       # zero length
    for t0, t1, s0, s1 in cases:
        def s_of_t(t):
            return s0 + (s1 - s0) * (t - t0) / (t1 - t0)

        rgb, depth = reference.integrate_segment(t0, t1, s0, s1, tf)
        if t1 == t0:
            assert depth == 0.0 and not rgb.any()
            continue
        want_rgb, want_depth = _quad_ea(_split_at_knots(t0, t1, s_of_t, knots),
                                        lambda t: tau(s_of_t(t)), lambda t: color(s_of_t(t)))
        np.testing.assert_allclose(depth, want_depth, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(rgb, want_rgb, rtol=1e-10, atol=1e-13)


def test_integrate_segment_step_transfer_function():
    # a repeated control point is a step; each side of it takes its own one-sided limit
    tf = {"color": [[0.5, 1.0, 0.0, 0.0], [0.5, 0.0, 1.0, 0.0]], "extinction": [[0.5, 1.0], [0.5, 3.0]]}
    rgb, depth = reference.integrate_segment(0.0, 2.0, 0.0, 1.0, tf)
    assert depth == pytest.approx(1.0 + 3.0, rel=1e-14)
    np.testing.assert_allclose(rgb, [1 - np.exp(-1.0), np.exp(-1.0) * (1 - np.exp(-3.0)), 0.0], rtol=1e-14)
    # viewed from the other side
    rgb, depth = reference.integrate_segment(0.0, 2.0, 1.0, 0.0, tf)
    np.testing.assert_allclose(rgb, [np.exp(-3.0) * (1 - np.exp(-1.0)), 1 - np.exp(-3.0), 0.0], rtol=1e-14)


def test_transfer_function_validation():
    with pytest.raises(ValueError):
        reference.integrate_segment(0, 1, 0, 1, {"color": [[1, 0, 0, 0], [0, 1, 1, 1]], "extinction": [[0, 1]]})
    with pytest.raises(ValueError):
        reference.integrate_segment(0, 1, 0, 1, {"color": [[0, 0, 0, 0]], "extinction": [[0, -1]]})


def _tet_scene(seed, points, tets, z_weight):
    """A scalar varying mostly front to back along z, and a TF with knots inside its range."""
    rng = np.random.default_rng(seed)
    scalar = z_weight * points[:, 2] + 0.3 * points[:, 0] - 0.2 * points[:, 1]
    tf = meshgen.random_tf(rng, scalar.min(), scalar.max(), n_color=3, n_ext=4, tau_max=2.5)
    return scalar, tf


@pytest.mark.parametrize("mesh", ["single", "two"])
def test_tets_match_quadrature(mesh):
    points, tets = meshgen.single_tet() if mesh == "single" else meshgen.two_tets()
    scalar, tf = _tet_scene(7, points, tets, 2.0)
    rng = np.random.default_rng(11)
    centroid = points.mean(axis=0)
    rays = [(centroid + np.array([0, 0, 5.0]), np.array([0, 0, -1.0]), -np.inf)]  # front to back along -z
    for _ in range(3):  # oblique rays through random interior points
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        w = rng.dirichlet(np.ones(4))
        p = w @ points[tets[rng.integers(len(tets))]]
        rays.append((p - 3.0 * d, d, -np.inf))
    rays.append((points[tets[0]].mean(axis=0), np.array([0.1, 0.2, 0.97]) / np.linalg.norm([0.1, 0.2, 0.97]), 0.0))
    for o, d, tmin in rays:
        got = reference.render_rays(points, tets, scalar, tf, o, d, tmin)
        want = _quad_ray(points, tets, scalar, tf, o, d, tmin)
        assert want[3] > 0.05, "the ray should cross the mesh"
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)  # brief: 1e-9; observed ~1e-14


def test_two_tets_ray_crosses_shared_face():
    points, tets = meshgen.two_tets()
    o, d = np.array([0.4, 0.4, 5.0]), np.array([0.0, 0.0, -1.0])
    t_in, t_out, s_in, s_out = reference.ray_segments(points, tets, points[:, 2], o, d)
    assert len(t_in) == 2 and t_out[0] == t_in[1]  # bit-identical at the shared face: no gap, no overlap
    np.testing.assert_allclose(s_out[0], s_in[1], rtol=1e-14)


# ---------------------------------------------------------------------------------------------------------------
# Analytic scenes
# ---------------------------------------------------------------------------------------------------------------

_CONST_TF = {"color": [[0.5, 0.2, 0.5, 0.8]], "extinction": [[0.5, 1.7]]}
_C = np.array([0.2, 0.5, 0.8])
_TAU = 1.7


@pytest.mark.parametrize("n, size", [(3, 8), (2, 5)])
@pytest.mark.parametrize("axis, sign", list(itertools.product(range(3), (1, -1))))
def test_constant_box_along_axis(n, size, axis, sign):
    # (2, 5): the middle pixel's ray runs along an edge shared by many tets; and for both sizes the pixels on
    # one image diagonal run inside the Kuhn faces x_i = x_j shared by two tets (duplicate segments).
    points, tets = meshgen.grid_mesh(n, n, n)
    scalar = np.full(len(points), 0.5)
    center = np.full(3, 0.5)
    eye = center.copy()
    eye[axis] += 5.0 * sign
    up = np.zeros(3)
    up[(axis + 1) % 3] = 1.0
    img = reference.render_reference(points, tets, scalar, _CONST_TF, eye=eye, center=center, up=up, width=size,
                                     height=size, ortho_half_height=0.45)
    alpha = -np.expm1(-_TAU * 1.0)
    np.testing.assert_allclose(img[..., 3], alpha, rtol=1e-12)
    np.testing.assert_allclose(img[..., :3], np.broadcast_to(_C * alpha, img[..., :3].shape), rtol=1e-12)


def test_face_and_edge_rays_are_counted_once():
    points, tets = meshgen.grid_mesh(2, 2, 2)
    d = np.array([0.0, 0.0, 1.0])
    for o in ([0.3, 0.3, -1.0], [0.5, 0.5, -1.0], [0.5, 0.2, -1.0], [0.0, 0.7, -1.0], [0.25, 0.75, -1.0]):
        # inside a diagonal face, along an interior edge, inside an axis face, on the boundary, generic
        t_in, t_out, _, _ = reference.ray_segments(points, tets, points[:, 2], o, d)
        assert np.all(t_in[1:] >= t_out[:-1] - 1e-12)
        np.testing.assert_allclose((t_out - t_in).sum(), 1.0, rtol=1e-12)


def test_overlapping_tets_are_an_error():
    points, tets = meshgen.single_tet()
    shifted = np.vstack([points, points + [0.0, 0.0, 0.1]])
    both = np.vstack([tets, tets + len(points)])
    with pytest.raises(ValueError, match="overlap"):
        reference.ray_segments(shifted, both, shifted[:, 2], points.mean(0) + [0, 0, 5.0], [0, 0, -1.0])


def test_zero_volume_tets_are_skipped():
    points, tets = meshgen.grid_mesh(2, 2, 2)
    flat = np.array([[0, 1, 2, 3]])  # four coplanar points on the interior grid plane x = 0.5
    flat_pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.5], [0.0, 0.5, 0.5]]) + [0.5, 0, 0]
    pts2 = np.vstack([points, flat_pts])
    tets2 = np.vstack([tets, flat + len(points)])
    kw = dict(eye=(5.0, 0.3, 0.3), center=(0.0, 0.3, 0.3), up=(0, 0, 1), width=6, height=6, ortho_half_height=0.25)
    a = reference.render_reference(points, tets, points[:, 0], _CONST_TF, **kw)
    b = reference.render_reference(pts2, tets2, pts2[:, 0], _CONST_TF, **kw)
    np.testing.assert_array_equal(a, b)


def _box_exit(e, d, lo=0.0, hi=1.0):
    """Distance from a point inside the box to its boundary along unit direction d (slab method)."""
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (hi - e) / d, np.where(d < 0, (lo - e) / d, np.inf))
    return t.min(axis=-1)


def test_perspective_eye_inside_box_integrates_only_ahead():
    points, tets = meshgen.grid_mesh(3, 3, 3)
    scalar = np.full(len(points), 0.5)
    eye = np.array([0.3, 0.4, 0.6])
    kw = dict(eye=eye, center=(0.9, 0.7, 0.2), up=(0, 0, 1), width=7, height=5, fov_deg=100.0)
    img = reference.render_reference(points, tets, scalar, _CONST_TF, **kw)
    _, dirs, tmin = reference.camera_rays(**kw)
    assert tmin == 0.0
    alpha = -np.expm1(-_TAU * _box_exit(eye, dirs))
    np.testing.assert_allclose(img[..., 3], alpha, rtol=1e-12)
    np.testing.assert_allclose(img[..., :3], _C * alpha[..., None], rtol=1e-12)


def test_camera_conventions_ortho():
    kw = dict(eye=(0, 0, 5), center=(0, 0, 0), up=(0, 1, 0), width=6, height=4, ortho_half_height=1.0)
    origins, dirs, tmin = reference.camera_rays(**kw)
    assert origins.shape == dirs.shape == (4, 6, 3) and tmin == -np.inf
    np.testing.assert_array_equal(dirs, np.broadcast_to([0.0, 0.0, -1.0], dirs.shape))
    # pixel (column 0, row 0) is the top-left one: x < 0, y > 0; the image is W/H = 1.5 times wider than high
    np.testing.assert_allclose(origins[0, 0], [-(1 - 1 / 6) * 1.5, 1 - 1 / 4, 5.0], rtol=1e-15)
    np.testing.assert_allclose(origins[-1, -1], [(1 - 1 / 6) * 1.5, -(1 - 1 / 4), 5.0], rtol=1e-15)
    # and a tet in the top-left quadrant only shows in the top-left quarter of the stored image
    points = np.array([[-1.2, 0.2, 0.0], [-0.2, 0.2, 0.0], [-0.7, 0.9, 0.0], [-0.7, 0.5, 0.8]])
    tets = meshgen.orient_positive(points, np.array([[0, 1, 2, 3]]))
    img = reference.render_reference(points, tets, points[:, 2], _CONST_TF, **kw)
    covered = img[..., 3] > 0
    assert covered[:2, :3].any() and not covered[2:, :].any() and not covered[:, 3:].any()


def test_camera_conventions_perspective():
    kw = dict(eye=(0, 0, 5), center=(0, 0, 0), up=(0, 1, 0), width=4, height=2, fov_deg=90.0)
    origins, dirs, tmin = reference.camera_rays(**kw)
    assert tmin == 0.0
    np.testing.assert_array_equal(origins, np.broadcast_to([0.0, 0.0, 5.0], origins.shape))
    want = np.array([-0.75 * 2.0, 0.5, -1.0])  # x = -0.75, tan(45 deg) = 1, W/H = 2; y = 0.5
    np.testing.assert_allclose(dirs[0, 0], want / np.linalg.norm(want), rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=-1), 1.0, rtol=1e-15)
    with pytest.raises(ValueError):
        reference.camera_rays((0, 0, 5), (0, 0, 0), (0, 1, 0), 4, 4)
    with pytest.raises(ValueError):
        reference.camera_rays((0, 0, 5), (0, 0, 0), (0, 1, 0), 4, 4, fov_deg=30, ortho_half_height=1)


def _smooth_scalar(points):
    return np.sin(3.0 * points[:, 0]) + points[:, 1] ** 2 + 0.5 * points[:, 2]


def test_u_shape_is_composite_of_its_columns():
    # Viewed along +x, the U is three disjoint slabs in x; a ray over the gap leaves the first arm and re-enters
    # in the second, and its colour must be C0 + T0 C1 + T0 T1 C2 with alpha 1 - T0 T1 T2.
    keep = meshgen.u_shape_cells(3, 1)
    points, tets = meshgen.u_shape(3, 1)
    scalar = _smooth_scalar(points)
    tf = meshgen.random_tf(np.random.default_rng(3), scalar.min(), scalar.max(), n_color=4, n_ext=4, tau_max=4.0)
    kw = dict(eye=(-5.0, 0.5, 0.5), center=(0.0, 0.5, 0.5), up=(0, 0, 1), width=9, height=5, ortho_half_height=0.3)
    full = reference.render_reference(points, tets, scalar, tf, **kw)
    color, transmit = np.zeros(full.shape[:2] + (3,)), np.ones(full.shape[:2])
    for i in range(3):
        cols = keep.copy()
        cols[np.arange(3) != i] = False
        p, t = meshgen.grid_cells_mesh(cols)
        part = reference.render_reference(p, t, _smooth_scalar(p), tf, **kw)
        color += transmit[..., None] * part[..., :3]
        transmit *= 1.0 - part[..., 3]
        if i == 1:
            over_gap = part[..., 3] == 0
    assert over_gap.any() and (full[over_gap, 3] > 0.1).all(), "some rays must cross both arms through the gap"
    np.testing.assert_allclose(full[..., :3], color, rtol=0, atol=1e-13)
    np.testing.assert_allclose(full[..., 3], 1.0 - transmit, rtol=0, atol=1e-13)


def test_block_with_hole_chord_lengths():
    points, tets = meshgen.block_with_hole(3, 3)
    scalar = np.full(len(points), 0.5)
    for axis, eye, up in ((2, (0.5, 0.5, 5.0), (0, 1, 0)), (0, (5.0, 0.5, 0.5), (0, 0, 1))):
        kw = dict(eye=eye, center=(0.5, 0.5, 0.5), up=up, width=9, height=9, ortho_half_height=0.5)
        img = reference.render_reference(points, tets, scalar, _CONST_TF, **kw)
        origins, _, _ = reference.camera_rays(**kw)
        mid = np.abs(origins - 0.5) < 1 / 6  # over the hole's middle third, per coordinate
        if axis == 2:  # down the hole: nothing; elsewhere the full height
            length = np.where(mid[..., 0] & mid[..., 1], 0.0, 1.0)
        else:  # across the hole: two slabs of 1/3 each
            length = np.where(mid[..., 1], 2 / 3, 1.0)
        np.testing.assert_allclose(img[..., 3], -np.expm1(-_TAU * length), rtol=1e-12, atol=0)
        assert (img[..., 3] == 0).sum() == (9 if axis == 2 else 0)


@pytest.mark.parametrize("jitter", [None, 1e-6, 0.0], ids=["uniform", "slivers", "lattice"])
def test_random_delaunay_box_chords(jitter):
    # 1e-6: near-cospherical lattice, slivers with |6V| ~ 1e-9 h^3 are kept; 0: exact lattice, the flat tets
    # Qhull emits (118 of 754 here) are dropped by random_delaunay and what is left must still fill the box
    rng = np.random.default_rng(5)
    points, tets = meshgen.random_delaunay(rng, 150, jitter=jitter)
    vol = meshgen.signed_volumes(points, tets)
    assert (vol > 0).all() and vol.sum() / 6 == pytest.approx(1.0, rel=1e-12)
    scalar = np.full(len(points), 0.5)
    kw = dict(eye=(3.0, 2.0, 4.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=10, height=10, ortho_half_height=0.5)
    img = reference.render_reference(points, tets, scalar, _CONST_TF, **kw)
    origins, dirs, _ = reference.camera_rays(**kw)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (0.0 - origins) / dirs, (1.0 - origins) / dirs
    chord = np.clip(np.maximum(t1, t2).min(-1) - np.minimum(t1, t2).max(-1), 0.0, None)  # slab method
    assert (chord > 0).sum() > 30
    np.testing.assert_allclose(img[..., 3], -np.expm1(-_TAU * chord), rtol=1e-12, atol=1e-15)


def test_random_delaunay_hull_chords():
    rng = np.random.default_rng(9)
    points, tets = meshgen.random_delaunay(rng, 80, corners=False)
    hull = scipy.spatial.ConvexHull(points)
    scalar = np.full(len(points), 0.5)
    kw = dict(eye=(-2.0, 3.0, 1.0), center=(0.5, 0.5, 0.5), up=(0, 0, 1), width=8, height=8, fov_deg=20.0)
    img = reference.render_reference(points, tets, scalar, _CONST_TF, **kw)
    origins, dirs, _ = reference.camera_rays(**kw)
    n, h = hull.equations[:, :3], hull.equations[:, 3]  # inside: n.x + h <= 0
    num, den = -(origins @ n.T + h), dirs @ n.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    t_in = np.where(den < 0, t, -np.inf).max(-1)
    t_out = np.where(den > 0, t, np.inf).min(-1)
    chord = np.clip(t_out - np.maximum(t_in, 0.0), 0.0, None)
    assert (chord > 0).sum() > 10
    np.testing.assert_allclose(img[..., 3], -np.expm1(-_TAU * chord), rtol=1e-11, atol=1e-14)


# ---------------------------------------------------------------------------------------------------------------
# Mesh generators
# ---------------------------------------------------------------------------------------------------------------

def _boundary_faces(tets):
    faces = np.sort(tets[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]].reshape(-1, 3), axis=1)
    uniq, counts = np.unique(faces, axis=0, return_counts=True)
    assert counts.max() <= 2, "a face is shared by more than two tets"
    return uniq[counts == 1]


def _hole_cells(n, nz):
    i, j, _ = np.indices((n, n, nz))
    return ~((i // (n // 3) == 1) & (j // (n // 3) == 1))


@pytest.mark.parametrize("make, keep, size", [
    (lambda: meshgen.grid_mesh(3, 2, 4, lo=(-1, 0, 0), hi=(1, 0.5, 2)), np.ones((3, 2, 4), bool), (2, 0.5, 2)),
    (lambda: meshgen.block_with_hole(3, 2), _hole_cells(3, 2), (1, 1, 1)),
    (lambda: meshgen.block_with_hole(6, 1), _hole_cells(6, 1), (1, 1, 1)),
    (lambda: meshgen.u_shape(3, 2), meshgen.u_shape_cells(3, 2), (1, 1, 1))], ids=["box", "hole3", "hole6", "u"])
def test_grid_meshes_are_conforming(make, keep, size):
    points, tets = make()
    assert points.dtype == np.float64 and tets.dtype == np.int64
    assert (meshgen.signed_volumes(points, tets) > 0).all()
    assert len(np.unique(tets)) == len(points)
    h = np.array(size) / keep.shape
    assert meshgen.signed_volumes(points, tets).sum() / 6 == pytest.approx(keep.sum() * h.prod(), rel=1e-13)
    # Conforming: every face not on the outer surface is shared by exactly two tets. So the unshared faces are
    # axis-aligned (a diagonal Kuhn face left unmatched would not be) and their area is the union's surface.
    bf = points[_boundary_faces(tets)]
    assert np.all(np.ptp(bf, axis=1).min(axis=1) == 0)
    area = 0.5 * np.linalg.norm(np.cross(bf[:, 1] - bf[:, 0], bf[:, 2] - bf[:, 0]), axis=1).sum()
    padded = np.pad(keep, 1).astype(int)
    exposed = [np.abs(np.diff(padded, axis=k)).sum() for k in range(3)]  # cube faces between kept and not
    want = sum(e * np.prod(np.delete(h, k)) for k, e in enumerate(exposed))
    assert area == pytest.approx(want, rel=1e-13)


def test_grid_mesh_volume_and_vertices():
    points, tets = meshgen.grid_mesh(2, 3, 4, lo=(0, 0, 0), hi=(1, 1.5, 2))
    assert len(points) == 3 * 4 * 5 and len(tets) == 6 * 24
    assert meshgen.signed_volumes(points, tets).sum() / 6 == pytest.approx(3.0, rel=1e-14)
    np.testing.assert_array_equal(np.unique(points[:, 1]), np.linspace(0, 1.5, 4))


def test_random_tf_knots_inside_range():
    tf = meshgen.random_tf(np.random.default_rng(0), -2.0, 3.0, 5, 6, 7.0)
    cs, es = np.array(tf["color"]), np.array(tf["extinction"])
    assert cs.shape == (5, 4) and es.shape == (6, 2)
    for xs in (cs[:, 0], es[:, 0]):
        assert (xs > -2.0).all() and (xs < 3.0).all() and (np.diff(xs) >= 0).all()
    assert (es[:, 1] >= 0).all() and (es[:, 1] <= 7.0).all()


def test_orient_positive():
    points, tets = meshgen.single_tet()
    flipped = tets[:, [1, 0, 2, 3]]
    assert (meshgen.signed_volumes(points, flipped) < 0).all()
    fixed = meshgen.orient_positive(points, flipped)
    assert (meshgen.signed_volumes(points, fixed) > 0).all() and sorted(fixed[0]) == sorted(tets[0])
