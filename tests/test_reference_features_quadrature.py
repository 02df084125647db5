"""The float64 reference's shading, isosurfaces and clip planes together on a random mesh, against an independent
walk (barycentric coordinates, not the reference's face planes) and adaptive quadrature of the integral."""

import pathlib
import sys

import numpy as np
import scipy.integrate

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # tests/ is not a package: any --import-mode
import meshgen  # noqa: E402
import reference  # noqa: E402
from reference import Features, Iso, Shade  # noqa: E402

T_TOL = 1e-12  # depths in a unit box seen from a few units away


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _walk(points, tets, scalar, o, d):
    """The ray's tets from barycentric coordinates (not the reference's face planes), in ray order: rows of
    (t0, t1, s0, s1) and each tet's gradient, by solving for it from its own vertices."""
    P = points[tets]
    A = np.concatenate([P.transpose(0, 2, 1), np.ones((len(tets), 1, 4))], axis=1)
    l0 = np.linalg.solve(A, np.broadcast_to(np.append(o, 1.0), (len(tets), 4))[..., None])[..., 0]
    dl = np.linalg.solve(A, np.broadcast_to(np.append(d, 0.0), (len(tets), 4))[..., None])[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -l0 / dl
    lo = np.where(dl > 0, t, -np.inf).max(axis=1)
    hi = np.where(dl < 0, t, np.inf).min(axis=1)
    k = np.nonzero(hi > lo + 1e-12)[0]
    k = k[np.argsort(lo[k])]
    sv = scalar[tets[k]]
    s0 = ((l0[k] + lo[k, None] * dl[k]) * sv).sum(1)
    s1 = ((l0[k] + hi[k, None] * dl[k]) * sv).sum(1)
    grad = np.linalg.solve(P[k, 1:] - P[k, :1], (sv[:, 1:] - sv[:, :1])[..., None])[..., 0]
    return np.stack([lo[k], hi[k], s0, s1], axis=1), grad


def _quad_features_ray(points, tets, scalar, tf, o, d, shade, iso, plane):
    """RGBA and hit of one ray with SHADE, one opaque ISO and one clip PLANE (nx, ny, nz, D), by adaptive quadrature
    of int c'(s) tau(s) T dt over the pieces between TF knots, T from the exact optical depth of each piece."""
    cs, es = np.array(tf["color"]), np.array(tf["extinction"])
    knots = np.unique(np.concatenate([cs[:, 0], es[:, 0]]))

    def tau(s):
        return np.interp(s, es[:, 0], es[:, 1])

    def color(s):
        return np.array([np.interp(s, cs[:, 0], cs[:, k]) for k in (1, 2, 3)])

    n_p, D = np.array(plane[:3]), plane[3]
    t_cut = (D - n_p @ o) / (n_p @ d)
    c_lo, c_hi = (-np.inf, t_cut) if n_p @ d > 0 else (t_cut, np.inf)
    to_light = -_unit(shade.light)
    h = _unit(to_light - d)
    rows, grads = _walk(points, tets, scalar, o, d)
    C, depth = np.zeros(3), 0.0
    for (t0, t1, s0, s1), g in zip(rows, grads):
        n = _unit(g)
        F = shade.ambient + shade.diffuse * abs(n @ to_light)
        S = shade.specular * abs(n @ h) ** shade.specular_power

        def s_of(t, t0=t0, t1=t1, s0=s0, s1=s1):
            return s0 + (s1 - s0) * (t - t0) / (t1 - t0)

        t_iso = t0 + (iso.value - s0) / (s1 - s0) * (t1 - t0) if (s0 - iso.value) * (s1 - iso.value) < 0 else None
        a, b = max(t0, c_lo), min(t1, c_hi)
        stop = t_iso is not None and a <= t_iso <= b
        b = t_iso if stop else b
        if b > a:
            cuts = sorted({a, b} | {t0 + (k - s0) / (s1 - s0) * (t1 - t0) for k in knots
                                    if s0 != s1 and a < t0 + (k - s0) / (s1 - s0) * (t1 - t0) < b})
            for pa, pb in zip(cuts[:-1], cuts[1:]):
                ta, tb = tau(s_of(pa)), tau(s_of(pb))

                def integrand(t, pa=pa, pb=pb, ta=ta, tb=tb, before=depth):
                    u = t - pa
                    return ((F * color(s_of(t)) + S) * tau(s_of(t))
                            * np.exp(-(before + ta * u + (tb - ta) * u * u / (2 * (pb - pa)))))

                C += scipy.integrate.quad_vec(integrand, pa, pb, epsabs=1e-14, epsrel=1e-12)[0]
                depth += 0.5 * (pb - pa) * (ta + tb)
        if stop:
            return np.append(C + np.exp(-depth) * (F * color(iso.value) + S), 1.0), t_iso
    return np.append(C, -np.expm1(-depth)), np.inf


def test_everything_on_a_random_mesh_matches_quadrature():
    """A random Delaunay box, s = |p - c|^2 (a PL field, gradients varying per tet), a TF with knots inside its
    range, a directional light, an opaque isosurface (a PL sphere) and a clip plane, perspective: the reference
    against an independent walk (barycentric coordinates) and adaptive quadrature, to 1e-9 (quadrature's own
    accuracy ~1e-12); the hit depth to T_TOL."""
    rng = np.random.default_rng(8)
    points, tets = meshgen.random_delaunay(rng, 40)
    scalar = ((points - [0.45, 0.5, 0.55]) ** 2).sum(axis=1)
    tf = meshgen.random_tf(rng, scalar.min(), scalar.max(), n_color=4, n_ext=4, tau_max=3.0)
    shade = Shade(light=(0.4, -1.0, -0.3))
    iso, plane = Iso(0.15), (0.2, 1.0, 0.5, 0.9)
    kw = dict(eye=(2.4, 1.9, -1.2), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=6, height=5, fov_deg=16.0)
    img, _, hit = reference.render_reference(points, tets, scalar, tf, features=Features(shade, (iso,), (plane,)),
                                             aov=True, **kw)
    o, d, _ = reference.camera_rays(**kw)
    for j, i in np.ndindex(img.shape[:2]):
        want, want_hit = _quad_features_ray(points, tets, scalar, tf, o[j, i], d[j, i], shade, iso, plane)
        np.testing.assert_allclose(img[j, i], want, rtol=0, atol=1e-9, err_msg=f"pixel {j, i}")
        assert hit[j, i] == want_hit or abs(hit[j, i] - want_hit) <= T_TOL
    assert 3 < np.isfinite(hit).sum() < hit.size - 3, "some rays should hit the sphere and some miss it"
