"""The float64 reference's shading, isosurfaces, clip planes and surfaces (tests/reference_features.py) against
analytic answers: linear fields in a box, an L1 ball, boxes cut by planes and a flat quad (all of them together on
a random mesh, against quadrature: test_reference_features_quadrature.py).

Every answer here is exact in float64, so the tolerances are rounding-sized (stated per test); the kernels,
checked against this reference, get the shading issue's: 2e-4 per channel, 1e-5 of the extent for depths and
chord lengths."""

import pathlib
import sys

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # tests/ is not a package: any --import-mode
import meshgen  # noqa: E402
import reference  # noqa: E402
from reference import Features, Iso, Shade, Surface  # noqa: E402

TAU = 1.3
C_LO, C_HI = np.array([0.1, 0.8, 0.3]), np.array([0.9, 0.2, 0.6])
RGB_TOL = 1e-12  # colours are O(1); float64 rounding through ea_piece and the compositing is ~1e-15
T_TOL = 1e-12    # depths in a unit box seen from a few units away


def _tf(s_lo, s_hi, tau=TAU):
    """Colour linear from C_LO at s_lo to C_HI at s_hi, constant extinction TAU."""
    return {"color": [[s_lo, *C_LO], [s_hi, *C_HI]], "extinction": [[0.5 * (s_lo + s_hi), tau]]}


def _tf_color(s, s_lo, s_hi):
    w = (np.asarray(s) - s_lo) / (s_hi - s_lo)
    return C_LO + w[..., None] * (C_HI - C_LO)


def _box_interval(o, d, lo=0.0, hi=1.0):
    """(t_a, t_b) of each ray in the box [lo, hi]^3 by the slab method (t_a > t_b: a miss)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    return np.nanmax(np.minimum(t1, t2), axis=-1), np.nanmin(np.maximum(t1, t2), axis=-1)


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


_ORTHO = dict(eye=(-3.0, -0.8, 1.6), center=(0.5, 0.5, 0.5), up=(0, 0, 1), width=9, height=7, ortho_half_height=0.55)
_PERSP = dict(eye=(-2.2, -1.1, 1.9), center=(0.5, 0.5, 0.5), up=(0, 0, 1), width=9, height=7, fov_deg=28.0)


# ---------------------------------------------------------------------------------------------------------------
# Shading
# ---------------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("camera", [_ORTHO, _PERSP], ids=["ortho", "perspective"])
@pytest.mark.parametrize("light", [(0.0, 0.0, -1.0), None], ids=["directional", "headlight"])
def test_shaded_linear_box_matches_the_analytic_integral(camera, light):
    """s = g.x + 0.2 with |g| = 0.5, n = (0.6, 0, 0.8): along each ray s is linear, the lit colour
    F c(s) + S (F = 0.1 + 0.7 |n.l|, S = 0.2 |n.h|^10) too, and int_0^L (A + B u) tau e^(-tau u) du =
    A (1 - e^(-tau L)) + B ((1 - e^(-tau L)) / tau - L e^(-tau L)). Alpha is the unshaded one, bit for bit."""
    points, tets = meshgen.grid_mesh(2, 2, 2)
    g = np.array([0.3, 0.0, 0.4])
    scalar = points @ g + 0.2
    s_lo, s_hi = 0.2, 0.9
    tf = _tf(s_lo, s_hi)
    img = reference.render_reference(points, tets, scalar, tf, features=Features(shade=Shade(light=light)), **camera)
    plain = reference.render_reference(points, tets, scalar, tf, **camera)

    o, d, _ = reference.camera_rays(**camera)
    t_a, t_b = _box_interval(o, d)
    t_a = np.maximum(t_a, 0.0) if "fov_deg" in camera else t_a
    L = np.clip(t_b - t_a, 0.0, None)
    n = np.array([0.6, 0.0, 0.8])
    to_light = -d if light is None else np.broadcast_to([0.0, 0.0, 1.0], d.shape)
    h = _unit(to_light - d)
    F = 0.1 + 0.7 * np.abs(to_light @ n)
    S = 0.2 * np.abs(h @ n) ** 10
    s_a = (o + t_a[..., None] * d) @ g + 0.2
    A = F[..., None] * _tf_color(s_a, s_lo, s_hi) + S[..., None]
    B = F[..., None] * ((d @ g)[..., None] * (C_HI - C_LO) / (s_hi - s_lo))
    e = np.exp(-TAU * L)[..., None]
    want = A * (1 - e) + B * ((1 - e) / TAU - L[..., None] * e)
    assert (L > 0.2).sum() > 20 and (L == 0).any(), "the view should cover the box and miss it too"
    np.testing.assert_allclose(img[..., :3], want, rtol=0, atol=RGB_TOL)
    np.testing.assert_array_equal(img[..., 3], plain[..., 3])
    np.testing.assert_allclose(img[..., 3], -np.expm1(-TAU * L), rtol=1e-13, atol=0)


def test_shading_is_linear_in_the_colour_across_tf_breakpoints():
    """One normal everywhere and an orthographic camera: F and S are the same for every piece, so the shaded
    image is F * rgb + S * alpha of the unshaded one, whatever the TF's knots (here inside the field's range)."""
    points, tets = meshgen.grid_mesh(3, 2, 2)
    g = np.array([0.2, -0.5, 0.3])
    scalar = points @ g
    tf = meshgen.random_tf(np.random.default_rng(4), scalar.min(), scalar.max(), n_color=5, n_ext=4, tau_max=3.0)
    light = (0.3, -1.0, 0.4)
    img = reference.render_reference(points, tets, scalar, tf, features=Features(shade=Shade(light=light)), **_ORTHO)
    plain = reference.render_reference(points, tets, scalar, tf, **_ORTHO)
    _, d, _ = reference.camera_rays(**_ORTHO)
    n, to_light = _unit(g), -_unit(light)
    F = 0.1 + 0.7 * abs(n @ to_light)
    S = 0.2 * abs(n @ _unit(to_light - d[0, 0])) ** 10
    assert (plain[..., 3] > 0.5).any()
    np.testing.assert_allclose(img[..., :3], F * plain[..., :3] + S * plain[..., 3:], rtol=0, atol=RGB_TOL)


def test_shading_takes_each_tets_own_normal_two_sided():
    """s = y + |x - 0.5| on a grid with a vertex plane at x = 0.5: normals (+-1, 1, 0)/sqrt 2 on the two halves.
    Seen along -z, s is constant on each ray: rgb = (F c(s) + S) alpha with the half's own F and S; the light,
    travelling along (-0.8, 0.6, 0), so l = (0.8, -0.6, 0), gives n.l = 0.2/sqrt 2 on one half and -1.4/sqrt 2
    on the other (two-sided: |n.l|)."""
    points, tets = meshgen.grid_mesh(2, 2, 2)
    scalar = points[:, 1] + np.abs(points[:, 0] - 0.5)
    tf = _tf(0.0, 1.5)
    kw = dict(eye=(0.5, 0.5, 5.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=8, height=8, ortho_half_height=0.45)
    shade = Shade(ambient=0.15, diffuse=0.6, specular=0.3, specular_power=4.0, light=(-0.8, 0.6, 0.0))
    img = reference.render_reference(points, tets, scalar, tf, features=Features(shade=shade), **kw)
    o, _, _ = reference.camera_rays(**kw)
    right = o[..., 0] > 0.5
    ndl = np.where(right, 0.2, 1.4) / np.sqrt(2)
    ndh = np.where(right, 0.1, 0.7)  # h = (0.8, -0.6, 1)/sqrt 2
    F, S = 0.15 + 0.6 * ndl, 0.3 * ndh ** 4
    alpha = -np.expm1(-TAU)
    want = (F[..., None] * _tf_color(o[..., 1] + np.abs(o[..., 0] - 0.5), 0.0, 1.5) + S[..., None]) * alpha
    assert right.any() and (~right).any()
    np.testing.assert_allclose(img[..., :3], want, rtol=0, atol=RGB_TOL)


def test_zero_gradient_and_neutral_shading_leave_the_image_alone():
    """A constant field (zero gradient) is unshaded, and ambient 1, diffuse 0, specular 0 multiplies every piece
    by exactly 1: both bit for bit the unshaded image, as is an empty Features record."""
    rng = np.random.default_rng(2)
    points, tets = meshgen.random_delaunay(rng, 60)
    smooth = np.sin(3.0 * points[:, 0]) + points[:, 1] ** 2
    tf = meshgen.random_tf(rng, smooth.min(), smooth.max(), n_color=4, n_ext=4, tau_max=4.0)
    for scalar, shade in ((np.full(len(points), 0.7), Shade(light=(1.0, 2.0, 3.0))),
                          (smooth, Shade(ambient=1.0, diffuse=0.0, specular=0.0)), (smooth, None)):
        plain = reference.render_reference(points, tets, scalar, tf, **_PERSP)
        img = reference.render_reference(points, tets, scalar, tf, features=Features(shade=shade), **_PERSP)
        assert (plain[..., 3] > 0).sum() > 10
        np.testing.assert_array_equal(img, plain)


# ---------------------------------------------------------------------------------------------------------------
# Isosurfaces
# ---------------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("camera", [_ORTHO, _PERSP], ids=["ortho", "perspective"])
@pytest.mark.parametrize("shade", [None, Shade(light=(0.2, 1.0, -0.5))], ids=["surface-light", "shaded"])
def test_plane_isosurface_of_a_linear_field(camera, shade):
    """s = x, iso 0.37 opaque: the plane x = 0.37. Covered where the ray meets it inside the box, hit at
    t* = (0.37 - o_x) / d_x; the volume in front of it integrated (constant colour c: c (1 - e^(-tau D))), nothing
    behind it; the plane's colour lit with n = (1, 0, 0): 0.25 + 0.75 |d_x| without shading, Shade's model with
    (and then the volume's colour c too, lit with the same gradient)."""
    points, tets = meshgen.grid_mesh(3, 3, 3)
    c = np.array([0.2, 0.5, 0.8])
    tf = {"color": [[0.0, *c]], "extinction": [[0.0, TAU]]}
    iso_c = np.array([0.9, 0.3, 0.2])
    feat = Features(shade=shade, iso=(Iso(0.37, color=iso_c),))
    img, depth, hit = reference.render_reference(points, tets, points[:, 0], tf, features=feat, aov=True, **camera)

    o, d, _ = reference.camera_rays(**camera)
    t_a, t_b = _box_interval(o, d)
    t_star = (0.37 - o[..., 0]) / d[..., 0]
    p = o + t_star[..., None] * d
    covered = (t_b > t_a) & np.all((p[..., 1:] >= 0) & (p[..., 1:] <= 1), axis=-1)
    assert covered.sum() > 10 and (~covered & (t_b > t_a)).sum() > 3, "some rays should pass beside the plane"
    np.testing.assert_array_equal(np.isfinite(hit), covered)
    np.testing.assert_allclose(hit[covered], t_star[covered], rtol=0, atol=T_TOL)
    np.testing.assert_allclose(depth[t_b > t_a], t_a[t_b > t_a], rtol=0, atol=T_TOL)
    if shade is None:
        lit = (0.25 + 0.75 * np.abs(d[..., 0]))[..., None] * iso_c
        vol = np.broadcast_to(c, lit.shape)
    else:  # the volume, of the same gradient, is lit alike
        to_light = -_unit(shade.light)
        F, S = 0.1 + 0.7 * abs(to_light[0]), (0.2 * np.abs(_unit(to_light - d)[..., 0]) ** 10)[..., None]
        lit, vol = F * iso_c + S, F * c + S
    front = np.exp(-TAU * (t_star - t_a))[..., None]
    want_cov = vol * (1 - front) + front * lit
    want_open = vol * -np.expm1(-TAU * np.clip(t_b - t_a, 0, None))[..., None]
    np.testing.assert_allclose(img[covered, :3], want_cov[covered], rtol=0, atol=RGB_TOL)
    np.testing.assert_array_equal(img[covered, 3], 1.0)
    np.testing.assert_allclose(img[~covered, :3], want_open[~covered], rtol=0, atol=RGB_TOL)


def _octahedron_entry(o, d, center, r):
    """First entry of each ray into the L1 ball |p - center|_1 <= r: the 8 half-spaces sigma.(p - c) <= r by the
    slab method; +inf where the ray misses it."""
    sig = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T.astype(float)
    num = r - (o - center) @ sig.T
    den = d @ sig.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    t_in = np.where(den < 0, t, -np.inf).max(-1)
    t_out = np.where(den > 0, t, np.inf).min(-1)
    return np.where(t_in < t_out, t_in, np.inf)


@pytest.mark.parametrize("camera", [_ORTHO, _PERSP], ids=["ortho", "perspective"])
def test_l1_ball_isosurface(camera):
    """s = |p - c|_1 with c a grid vertex is linear on each Kuhn tet, so its PL field is exact and the isosurface
    s = 0.4 is the octahedron of radius 0.4: coverage and hit depth against the ray-polytope entry."""
    points, tets = meshgen.grid_mesh(4, 4, 4)
    c = np.full(3, 0.5)
    scalar = np.abs(points - c).sum(axis=1)
    tf = {"color": [[0.0, 0.5, 0.5, 0.5]], "extinction": [[0.0, 0.0]]}
    kw = dict(camera, width=15, height=13)
    _, _, hit = reference.render_reference(points, tets, scalar, tf, features=Features(iso=(Iso(0.4),)), aov=True,
                                           **kw)
    o, d, _ = reference.camera_rays(**kw)
    want = _octahedron_entry(o, d, c, 0.4)
    assert np.isfinite(want).sum() > 10 and np.isinf(want).sum() > 10
    np.testing.assert_array_equal(np.isfinite(hit), np.isfinite(want))
    np.testing.assert_allclose(hit[np.isfinite(want)], want[np.isfinite(want)], rtol=0, atol=T_TOL)


_HI = np.array([1.3, 0.7, 0.9])  # not dyadic: the two tets at a shared face interpolate s there differently


def _lattice_rays(points, x_plane):
    """Rays through vertices, edges and faces of the grid's vertex plane x = X_PLANE inside the box (and through
    generic points of it), both ways. (A ray meeting the plane only where it enters the mesh, on the isosurface's
    rim, is a graze: whether it hits is rounding's choice, and no test asks.)"""
    gy, gz = (np.unique(points[:, k]) for k in (1, 2))
    ys = [gy[1], gy[2], gy[3], 0.3 * _HI[1], 0.6 * _HI[1]]
    zs = [gz[1], gz[2], gz[3], 0.45 * _HI[2], 0.8 * _HI[2]]
    dirs = [(1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (1.0, 1.0, 1.0), (1.0, -0.5, 0.25), (1.0, 0.0, 1.0), (1.0, 0.7, 0.9)]
    o, d = [], []
    for y in ys:
        for z in zs:
            for v in dirs:
                for sign in (1.0, -1.0):
                    dv = sign * np.array(v)
                    o.append(np.array([x_plane, y, z]) - 2.0 * dv)
                    d.append(dv)
    return np.array(o), np.array(d)


def test_isovalue_at_vertex_values_is_crossed_once():
    """s = 0.37 x + 0.11 on a 4^3 grid of a 1.3 x 0.7 x 0.9 box: the value at the vertex plane x = 0.65 is every
    vertex's there. Rays through its vertices, edges and faces (the ties the carried node breaks) must each
    cross it exactly once: with opacity 0.5 and no volume, alpha is 0.5, never 0.75 (a double hit) or 0 (a hole),
    and opaque, the hit is on the plane. (Without the carried node, evaluating each tet's own entry value, 105 of
    these 300 rays see no crossing and 30 two or more.)"""
    points, tets = meshgen.grid_mesh(4, 4, 4, lo=(0, 0, 0), hi=tuple(_HI))
    scalar = 0.37 * points[:, 0] + 0.11
    x_plane = np.unique(points[:, 0])[2]
    tie = scalar[points[:, 0] == x_plane]
    assert np.all(tie == tie[0])
    tf = {"color": [[0.0, 1.0, 1.0, 1.0]], "extinction": [[0.0, 0.0]]}
    o, d = _lattice_rays(points, x_plane)
    t_a, t_b = _box_interval(o, _unit(d), 0.0, _HI)
    assert (t_b - t_a > 0.1).all()
    rgba = reference.render_rays(points, tets, scalar, tf, o, d, -np.inf, Features(iso=(Iso(tie[0], opacity=0.5),)))
    np.testing.assert_allclose(rgba[:, 3], 0.5, rtol=0, atol=1e-15)
    _, _, hit = reference.render_rays(points, tets, scalar, tf, o, d, -np.inf, Features(iso=(Iso(tie[0]),)), aov=True)
    np.testing.assert_allclose(hit, (x_plane - o[:, 0]) / _unit(d)[:, 0], rtol=0, atol=T_TOL)


def test_extreme_isovalues_follow_the_case_test():
    """s >= value is above (vtkTetra::Contour). With s = x on the unit box, seen along +-x (every s on these rays
    is exact), the minimum 0 is never crossed and the maximum 1, the face x = 1, is crossed once, at the face.
    (On generic rays the values at the mesh's boundary are interpolated, so an isovalue equal to the field's
    extreme there is hit or missed as the rounding falls: a graze of a flat isosurface, which no test asks.)"""
    points, tets = meshgen.grid_mesh(4, 4, 4)
    tf = {"color": [[0.0, 1.0, 1.0, 1.0]], "extinction": [[0.0, 0.0]]}
    o, d = _lattice_rays(points, 0.5)
    axis = ~d[:, 1:].any(axis=1)
    o, d = o[axis], d[axis]
    assert len(o) == 50
    rgba = reference.render_rays(points, tets, points[:, 0], tf, o, d, -np.inf, Features(iso=(Iso(0.0, 0.5),)))
    np.testing.assert_array_equal(rgba[:, 3], 0.0)
    rgba = reference.render_rays(points, tets, points[:, 0], tf, o, d, -np.inf, Features(iso=(Iso(1.0, 0.5),)))
    np.testing.assert_array_equal(rgba[:, 3], 0.5)
    _, _, hit = reference.render_rays(points, tets, points[:, 0], tf, o, d, -np.inf, Features(iso=(Iso(1.0),)),
                                      aov=True)
    np.testing.assert_array_equal(hit, (1.0 - o[:, 0]) / d[:, 0])


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_semi_transparent_isosurfaces_composite_in_depth_order(sign):
    """Two isosurfaces of s = x (0.3 with opacity 0.4, 0.7 with 0.5, colour from the TF at the value) seen along
    +x and -x, no volume: the front one's O1 c1 plus (1 - O1) O2 c2, alpha 1 - (1 - O1)(1 - O2)."""
    points, tets = meshgen.grid_mesh(3, 2, 2)
    tf = {"color": [[0.0, *C_LO], [1.0, *C_HI]], "extinction": [[0.0, 0.0]]}
    isos = (Iso(0.3, opacity=0.4), Iso(0.7, opacity=0.5))
    o = np.array([[0.5 - 3.0 * sign, 0.3, 0.6]])
    d = np.array([[sign, 0.0, 0.0]])
    rgba = reference.render_rays(points, tets, points[:, 0], tf, o, d, -np.inf, Features(iso=isos))[0]
    near, far = isos if sign > 0 else isos[::-1]
    lit = 0.25 + 0.75  # n = (1, 0, 0) along the ray
    want = near.opacity * lit * _tf_color(near.value, 0, 1) + (1 - near.opacity) * far.opacity * lit * _tf_color(
        far.value, 0, 1)
    np.testing.assert_allclose(rgba[:3], want, rtol=0, atol=1e-15)
    assert rgba[3] == pytest.approx(1 - 0.6 * 0.5, abs=1e-15)


def test_cell_data_has_no_isosurfaces():
    points, tets = meshgen.grid_mesh(2, 2, 2)
    tf = _tf(0.0, 1.0)
    cell = np.linspace(0.0, 1.0, len(tets))
    with pytest.raises(ValueError, match="iso: needs point data"):
        reference.render_reference(points, tets, cell, tf, features=Features(iso=(Iso(0.5),)), **_ORTHO)
    # shading of cell data: zero gradient, so the plain image
    plain = reference.render_reference(points, tets, cell, tf, **_ORTHO)
    shaded = reference.render_reference(points, tets, cell, tf, features=Features(shade=Shade()), **_ORTHO)
    np.testing.assert_array_equal(shaded, plain)


# ---------------------------------------------------------------------------------------------------------------
# Clip planes
# ---------------------------------------------------------------------------------------------------------------

_CONST = {"color": [[0.0, 0.2, 0.5, 0.8]], "extinction": [[0.0, TAU]]}


def _chord(img):
    """Chord lengths back from alpha = 1 - e^(-tau L)."""
    return -np.log1p(-img[..., 3]) / TAU


def _clipped_chord(o, d, planes, tmin=-np.inf):
    """Chord of each ray in the unit box intersected with the half-spaces n.p <= D, written out per plane."""
    t_a, t_b = _box_interval(o, d)
    t_a = np.maximum(t_a, tmin)
    for nx, ny, nz, D in planes:
        n = np.array([nx, ny, nz])
        num, den = D - o @ n, d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        t_a = np.where(den < 0, np.maximum(t_a, t), t_a)
        t_b = np.where(den > 0, np.minimum(t_b, t), t_b)
        t_b = np.where((den == 0) & (num < 0), -np.inf, t_b)
    return np.clip(t_b - t_a, 0.0, None)


_PLANES = [((1.0, 0.0, 0.0, 0.3),), ((1.0, 1.0, 0.0, 1.2),), ((0.3, -1.0, 0.5, 0.1), (-1.0, -0.2, 0.1, -0.35)),
           ((0.0, 0.0, 1.0, 0.55), (0.0, 0.0, -1.0, -0.45))]


@pytest.mark.parametrize("camera", [_ORTHO, _PERSP], ids=["ortho", "perspective"])
@pytest.mark.parametrize("planes", _PLANES, ids=["x<=0.3", "oblique", "wedge", "slab"])
def test_clip_planes_cut_the_chords_exactly(camera, planes):
    points, tets = meshgen.grid_mesh(3, 3, 3)
    img, depth, _ = reference.render_reference(points, tets, points[:, 0], _CONST, features=Features(clip=planes),
                                               aov=True, **camera)
    o, d, tmin = reference.camera_rays(**camera)
    want = _clipped_chord(o, d, planes, tmin)
    full = _clipped_chord(o, d, (), tmin)
    assert (want > 0.05).sum() > 5 and (want < full - 0.05).sum() > 3, "the cut should show"
    np.testing.assert_allclose(_chord(img), want, rtol=0, atol=1e-12)
    # the depth AOV is the first entry into what is left of the mesh
    o_sel, d_sel = o[want > 0], d[want > 0]
    entry = depth[want > 0]
    p = o_sel + entry[..., None] * d_sel
    on_boundary = np.isclose(p, 0, atol=1e-12) | np.isclose(p, 1, atol=1e-12)
    on_plane = np.zeros(len(p), dtype=bool)
    for nx, ny, nz, D in planes:
        on_plane |= np.isclose(p @ np.array([nx, ny, nz]), D, atol=1e-12)
    assert np.all(on_boundary.any(axis=-1) | on_plane | (entry == tmin))
    # without features the AOVs are the plain ones: the entry into the box, and no opaque hit
    _, depth, hit = reference.render_reference(points, tets, points[:, 0], _CONST, aov=True, **camera)
    t_a = np.maximum(_box_interval(o, d)[0], tmin)
    np.testing.assert_allclose(depth[full > 0], t_a[full > 0], rtol=0, atol=T_TOL)
    assert np.isinf(depth[full == 0]).all() and np.isinf(hit).all()


def test_clip_box_keeps_its_inside_and_a_parallel_plane_all_or_nothing():
    points, tets = meshgen.grid_mesh(3, 3, 3)
    kw = dict(eye=(0.5, 0.5, 5.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=10, height=10, ortho_half_height=0.5)
    o, _, _ = reference.camera_rays(**kw)
    box = (0.2, 0.1, 0.3, 0.7, 0.9, 0.6)
    img = reference.render_reference(points, tets, points[:, 0], _CONST, features=Features(clip_box=box), **kw)
    over = (o[..., 0] > 0.2) & (o[..., 0] < 0.7) & (o[..., 1] > 0.1) & (o[..., 1] < 0.9)
    np.testing.assert_allclose(_chord(img), np.where(over, 0.3, 0.0), rtol=0, atol=1e-12)
    # planes parallel to every ray (n.d = 0): x <= 0.45 keeps the rays left of it whole, the others lose all
    img = reference.render_reference(points, tets, points[:, 0], _CONST, features=Features(clip=((2, 0, 0, 0.9),)),
                                     **kw)
    np.testing.assert_allclose(_chord(img), np.where(o[..., 0] <= 0.45, 1.0, 0.0), rtol=0, atol=1e-12)


def test_clipping_cuts_isosurfaces_and_surfaces_too():
    """s = x viewed along +x: the iso 0.6 is hit at x = 0.6 unless the clip x <= 0.5 removes it; the clip x >= 0.65
    removes it and the volume in front of it; a surface beyond the clip is gone as well."""
    points, tets = meshgen.grid_mesh(3, 2, 2)
    o, d = np.array([[-2.0, 0.4, 0.3]]), np.array([[1.0, 0.0, 0.0]])
    quad = Surface([[0.8, -1, -1], [0.8, 2, -1], [0.8, 2, 2], [0.8, -1, 2]], [[0, 1, 2], [0, 2, 3]])

    def run(**kw):
        rgba, depth, hit = reference.render_rays(points, tets, points[:, 0], _CONST, o, d, -np.inf, Features(**kw),
                                                 aov=True)
        return rgba[0], depth[0], hit[0]

    assert run(iso=(Iso(0.6),))[2] == pytest.approx(2.6, abs=T_TOL)
    assert run(iso=(Iso(0.6),), clip=((1, 0, 0, 0.5),))[2] == np.inf
    rgba, depth, hit = run(iso=(Iso(0.6),), clip=((-1, 0, 0, -0.65),))
    assert hit == np.inf and depth == pytest.approx(2.65, abs=T_TOL)
    assert _chord(rgba) == pytest.approx(0.35, abs=1e-12)
    assert run(surfaces=(quad,))[2] == pytest.approx(2.8, abs=T_TOL)
    assert run(surfaces=(quad,), clip=((1, 0, 0, 0.7),))[2] == np.inf


# ---------------------------------------------------------------------------------------------------------------
# Surfaces
# ---------------------------------------------------------------------------------------------------------------

def test_surface_inside_the_volume_stops_the_ray():
    """A quad z = 0.3 over [0.2, 0.8]^2 in the unit box, seen from above at an angle: where a ray meets it, the
    volume above it (length (1 - 0.3) / |d_z|) is integrated, then its colour lit 0.25 + 0.75 |d_z| (vertex
    normals or not: today's light is flat); under shading with vertex normals m the lit colour uses m (the field
    is constant: the volume is unshaded); hit is its depth, and a nearer opaque isosurface wins."""
    points, tets = meshgen.grid_mesh(2, 2, 2)
    tri = [[0, 1, 2], [0, 2, 3]]
    verts = [[0.2, 0.2, 0.3], [0.8, 0.2, 0.3], [0.8, 0.8, 0.3], [0.2, 0.8, 0.3]]
    color = np.array([0.9, 0.85, 0.1])
    m = _unit([0.0, 0.6, 0.8])
    kw = dict(eye=(0.9, -1.0, 4.0), center=(0.5, 0.5, 0.3), up=(0, 1, 0), width=11, height=11, ortho_half_height=0.5)
    o, d, _ = reference.camera_rays(**kw)
    t_star = (0.3 - o[..., 2]) / d[..., 2]
    p = o + t_star[..., None] * d
    over = np.all((p[..., :2] >= 0.2) & (p[..., :2] <= 0.8), axis=-1)
    t_a, t_b = _box_interval(o, d)
    front = np.exp(-TAU * (t_star - t_a))[..., None]
    c = np.array([0.2, 0.5, 0.8])
    assert over.sum() > 10 and (~over).sum() > 10
    flat = (0.25 + 0.75 * np.abs(d[..., 2]))[..., None] * color
    for shade, normals, lit in ((None, None, flat), (None, [m] * 4, flat), (Shade(), [m] * 4, None)):
        if lit is None:
            F = 0.1 + 0.7 * np.abs(-d @ m)
            lit = F[..., None] * color + (0.2 * np.abs(-d @ m) ** 10)[..., None]
        feat = Features(shade=shade, surfaces=(Surface(verts, tri, color, normals),))
        img, _, hit = reference.render_reference(points, tets, np.full(len(points), 0.5), _CONST, features=feat,
                                                 aov=True, **kw)
        np.testing.assert_array_equal(np.isfinite(hit), over)
        np.testing.assert_allclose(hit[over], t_star[over], rtol=0, atol=T_TOL)
        np.testing.assert_allclose(img[over, :3], (c * (1 - front) + front * lit)[over], rtol=0, atol=RGB_TOL)
        np.testing.assert_array_equal(img[over, 3], 1.0)
        np.testing.assert_allclose(_chord(img[~over]), np.clip(t_b - t_a, 0, None)[~over], rtol=0, atol=1e-12)
    # an opaque isosurface above the quad (s = z = 0.6) hides it: hit is the isosurface's depth
    feat = Features(iso=(Iso(0.6),), surfaces=(Surface(verts, tri, color),))
    _, _, hit = reference.render_reference(points, tets, points[:, 2], _CONST, features=feat, aov=True, **kw)
    t_iso = (0.6 - o[..., 2]) / d[..., 2]
    np.testing.assert_allclose(hit[over], t_iso[over], rtol=0, atol=T_TOL)


# ---------------------------------------------------------------------------------------------------------------
# The frame
# ---------------------------------------------------------------------------------------------------------------

def test_moved_features_render_the_translated_scene():
    """Features.moved(offset) is the same scene in coordinates p - offset (the kernels' centred frame): a scene
    translated by OFFSET and rendered with its world features equals the original rendered with the moved ones."""
    points, tets = meshgen.grid_mesh(3, 3, 3)
    offset = np.array([12.5, -3.25, 0.75])
    quad = Surface([[0.2, 0.2, 0.7], [0.9, 0.2, 0.7], [0.9, 0.9, 0.7]], [[0, 1, 2]], (0.3, 0.9, 0.4))
    world = Features(Shade(light=(1.0, -0.5, 0.2)), (Iso(0.6),), ((1.0, 0.5, 0.0, 1.0 + 12.5 - 1.625),),
                     (12.6, -3.2, 0.8, 13.4, -2.3, 1.7), (Surface(quad.vertices + offset, quad.triangles, quad.color),))
    scalar = points[:, 0] + 0.3 * points[:, 2]
    cam = dict(_PERSP)
    a = reference.render_reference(points + offset, tets, scalar, _tf(0.0, 1.3), features=world,
                                   **dict(cam, eye=np.add(cam["eye"], offset), center=np.add(cam["center"], offset)))
    moved = world.moved(offset)
    b = reference.render_reference(points, tets, scalar, _tf(0.0, 1.3), features=moved, **cam)
    assert moved.clip[0][3] == pytest.approx(1.0)
    assert moved.clip_box == pytest.approx((0.1, 0.05, 0.05, 0.9, 0.95, 0.95))
    assert (b[..., 3] > 0).sum() > 10 and (b[..., 3] == 1).sum() > 3
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-11)


# ---------------------------------------------------------------------------------------------------------------
# The records
# ---------------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("make, message", [
    (lambda: Shade(ambient=-0.1), "shade: ambient must be a finite number >= 0"),
    (lambda: Shade(light=(0, 0, 0)), "shade: light must not be the zero vector"),
    (lambda: Iso(0.5, opacity=0.0), r"iso: opacity must be in \(0, 1\]"),
    (lambda: Iso(float("nan")), "iso: value must be finite"),
    (lambda: Features(clip=((0, 0, 0, 1),)), "clip: a plane's normal must not be the zero vector"),
    (lambda: Features(clip_box=(0, 0, 0, 1, -1, 1)), "clip_box: need x0 <= x1"),
    (lambda: Features(iso=(0.5,)), "features: iso holds Iso records"),
    (lambda: Surface([[0, 0, 0]], [[0, 1, 2]]), "surface: triangle indices out of range")])
def test_bad_records_are_value_errors(make, message):
    with pytest.raises(ValueError, match=message):
        make()
