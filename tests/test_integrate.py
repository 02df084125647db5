"""Kernel routines of cl/vf_integrate.h and cl/vf_special.h against float64 NumPy/SciPy twins of the same names."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.special import dawsn, erfcx

KERNELS = pathlib.Path(__file__).resolve().parent / "kernels" / "integrate_twin.cl"

# Tolerances of the brief; measured worst on PoCL (printed by test_ea_weights_grid with -s): 1.5e-7 abs, 3.8e-7 rel.
WEIGHT_ABS = 5e-7
WEIGHT_REL = 1e-5          # where the reference weight exceeds WEIGHT_REL_FLOOR
WEIGHT_REL_FLOOR = 1e-6
ALPHA_REL = 1e-6
SPECIAL_REL = 2e-7
GUARD_REL = 2e-6           # regression guard on the grid: 5x the worst relative error measured on PoCL (3.8e-7)
# Regimes of ea_weights by s = (x_f + x_b)/2 (mirror of the generated EA_S_POLY / EA_GL*_S).
REGIMES = (("series", 0.0, 0.25), ("gauss6", 0.25, 1.0), ("gauss8", 1.0, 2.0), ("closed", 2.0, np.inf))


# ----------------------------------------------------------------------------- float64 twins

_GL_X, _GL_W = np.polynomial.legendre.leggauss(64)
_U, _W = (_GL_X + 1) / 2, _GL_W / 2


def sf_erfcx(x):
    return erfcx(np.asarray(x, float))


def sf_dawson(x):
    return dawsn(np.asarray(x, float))


def ea_alpha(x_f, x_b):
    return -np.expm1(-(0.5 * np.asarray(x_f, float) + 0.5 * np.asarray(x_b, float)))


def ea_weights(x_f, x_b):
    """(w_f, w_b) in float64.  s <= 2: 64-node Gauss-Legendre on w_f = int (1 - e^-phi),
    w_b = int e^-phi (1 - e^-(s-phi)) with expm1 (exact to ~1e-15 there, no cancellation);
    s > 2: the erfcx / Dawson closed forms (zeta <= e^-2, no cancellation)."""
    x_f = np.asarray(x_f, float)
    x_b = np.asarray(x_b, float)
    s = 0.5 * x_f + 0.5 * x_b
    with np.errstate(all="ignore"):
        A, B = _U - _U * _U / 2, _U * _U / 2              # phi(u) = x_f A + x_b B
        Ar, Br = (1 - _U) - (1 - _U) ** 2 / 2, (1 - _U) ** 2 / 2  # s - phi(u) = x_b Ar + x_f Br
        phi = x_f[..., None] * A + x_b[..., None] * B
        rest = x_b[..., None] * Ar + x_f[..., None] * Br
        wf_q = np.sum(_W * -np.expm1(-phi), -1)
        wb_q = np.sum(_W * np.exp(-phi) * -np.expm1(-rest), -1)
        zeta = np.exp(-s)
        a = 0.5 * (x_b - x_f)
        ra = np.sqrt(np.abs(a))
        x0 = x_f / (2 * ra)
        psi_inc = np.sqrt(np.pi) / (2 * ra) * (erfcx(x0) - zeta * erfcx(ra + x0))
        y0 = x_b / (2 * ra)
        psi_dec = (dawsn(ra + y0) - zeta * dawsn(y0)) / ra
        psi_eq = -np.expm1(-x_f) / x_f
        psi = np.where(a > 0, psi_inc, np.where(a < 0, psi_dec, psi_eq))
        wf = np.where(s > 2, 1 - psi, wf_q)
        wb = np.where(s > 2, psi - zeta, wb_q)
        wf = np.where(np.isinf(s), 1.0, wf)
        wb = np.where(np.isinf(s), 0.0, wb)
    return wf, wb


# ----------------------------------------------------------------------------- device

@pytest.fixture(scope="module")
def prog(dev):
    from vfray.kernels import build

    return build(dev.context, KERNELS)


def _launch(dev, prog, name, x, out_shape, *scalars):
    import pyopencl as cl

    from vfray.kernels import kernel

    x = np.ascontiguousarray(x, np.float32)
    out = np.empty(out_shape, np.float32)
    mf = cl.mem_flags
    bx = cl.Buffer(dev.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=x)
    bo = cl.Buffer(dev.context, mf.WRITE_ONLY, max(out.nbytes, 4))
    ev = kernel(prog, name)(dev.queue, (out_shape[0],), None, bx, bo, *scalars)
    cl.enqueue_copy(dev.queue, out, bo, wait_for=[ev])
    return out, ev


def run_weights(dev, prog, xy):
    """ea_weights_twin on (N, 2) pairs -> (N, 4): w_f, w_b, ea_alpha, 0."""
    xy = np.asarray(xy, np.float32).reshape(-1, 2)
    return _launch(dev, prog, "ea_weights_twin", xy, (len(xy), 4))[0]


def run_scalar(dev, prog, name, x):
    x = np.asarray(x, np.float32).ravel()
    return _launch(dev, prog, name, x, (len(x),))[0]


# ----------------------------------------------------------------------------- checks

def weight_errors(out, xy):
    """Per-pair errors of the device weights against the float64 twin (on the float32 inputs the device saw)."""
    xy = np.asarray(xy, np.float32).astype(float)
    wf, wb = ea_weights(xy[:, 0], xy[:, 1])
    alpha = ea_alpha(xy[:, 0], xy[:, 1])
    o = out.astype(float)
    with np.errstate(all="ignore"):
        def rel(got, ref):
            return np.where(ref > WEIGHT_REL_FLOOR, np.abs(got - ref) / ref, 0.0)

        return {
            "abs_wf": np.abs(o[:, 0] - wf), "abs_wb": np.abs(o[:, 1] - wb),
            "rel_wf": rel(o[:, 0], wf), "rel_wb": rel(o[:, 1], wb),
            "rel_alpha": np.where(alpha > 0, np.abs(o[:, 2] - alpha) / np.where(alpha > 0, alpha, 1), np.abs(o[:, 2])),
            "sum_vs_alpha": np.abs(o[:, 0] + o[:, 1] - o[:, 2]) / np.maximum(o[:, 2], 1e-30),
        }


def check_weights(out, xy, what=""):
    """Assert the brief's accuracy and range requirements; returns the error arrays."""
    assert np.all(np.isfinite(out)), f"{what}: non-finite output at {np.asarray(xy)[~np.isfinite(out).all(1)][:5]}"
    wf32, wb32 = out[:, 0], out[:, 1]
    assert np.all((wf32 >= 0) & (wf32 <= 1) & (wb32 >= 0) & (wb32 <= 1)), f"{what}: weight outside [0, 1]"
    assert np.all(np.float32(wf32 + wb32) <= np.float32(1)), f"{what}: w_f + w_b > 1"
    err = weight_errors(out, xy)
    for key, tol in (("abs_wf", WEIGHT_ABS), ("abs_wb", WEIGHT_ABS), ("rel_wf", WEIGHT_REL), ("rel_wb", WEIGHT_REL),
                     ("rel_alpha", ALPHA_REL)):
        i = int(np.argmax(err[key]))
        assert err[key][i] <= tol, (f"{what}: {key} = {err[key][i]:.3g} > {tol:g} "
                                    f"at (x_f, x_b) = {tuple(np.asarray(xy)[i])}, got {out[i]}")
    return err


def grid_pairs():
    """{0} U log-spaced [1e-12, 1e6], all ordered pairs; equal and nearly equal pairs;
    strips across the regime boundaries."""
    v = np.concatenate([[0.0], np.logspace(-12, 6, 145)]).astype(np.float32)
    XF, XB = np.meshgrid(v, v)
    parts = [np.stack([XF.ravel(), XB.ravel()], 1)]
    base = np.logspace(-12, 6, 500).astype(np.float32)
    parts.append(np.stack([base, base], 1))
    for k in (1, 2, 5, 64, 1e3, 1e5):  # x (1 + k ulp), both orders
        near = (base.astype(float) * (1 + k * 2.0**-23)).astype(np.float32)
        parts += [np.stack([base, near], 1), np.stack([near, base], 1)]
    r = np.linspace(0, 1, 65)
    for sb in (0.25, 1.0, 2.0):
        for s in (sb * (1 - 2e-7), sb, sb * (1 + 2e-7)):
            parts.append(np.stack([2 * s * (1 - r), 2 * s * r], 1))
    return np.concatenate(parts).astype(np.float32)


# ----------------------------------------------------------------------------- tests

def test_twin_matches_mpmath():
    """The float64 twin itself, once, against mpmath.quad (30 digits) in every regime and extreme."""
    mp = pytest.importorskip("mpmath")  # the twin is checked when mpmath is there; the kernel tests never skip
    mp.mp.dps = 30
    pts = [(1e-12, 1e-12), (1e-12, 0.0), (0.0, 1e-8), (0.3, 0.01), (0.01, 0.3), (1.0, 3.0), (3.0, 1.0), (1.9, 2.1),
           (2.1, 1.9), (5.0, 5.0), (5.0, 5.000001), (10.0, 0.0), (0.0, 10.0), (100.0, 1e-3), (1e-3, 100.0),
           (1e6, 1e-12), (1e-12, 1e6), (1e4, 1e4 * (1 + 1e-7))]
    for x_f, x_b in pts:
        f, b = mp.mpf(x_f), mp.mpf(x_b)
        def phi(u):
            return f * u + (b - f) * u * u / 2

        cuts = [0, 1 / max(f, b, 1), 1] if max(f, b) > 1 else [0, 1]
        wf = mp.quad(lambda u: -mp.expm1(-phi(u)), cuts)
        wb = mp.quad(lambda u: u * (f * (1 - u) + b * u) * mp.exp(-phi(u)), cuts)
        got_f, got_b = ea_weights(x_f, x_b)
        assert abs(got_f - float(wf)) <= 1e-13 * float(wf) + 1e-300, (x_f, x_b, got_f, wf)
        assert abs(got_b - float(wb)) <= 1e-13 * float(wb) + 1e-300, (x_f, x_b, got_b, wb)


def _special_grid():
    return np.concatenate([np.linspace(0, 12, 120001), np.logspace(-38, 30, 6801),
                           [3.9999998, 4.0, 4.0000005, 0.4999999, 0.5, 5.0, 4.9999995]]).astype(np.float32)


@pytest.mark.parametrize("name", ["sf_erfcx", "sf_dawson"])
def test_special_functions(dev, prog, name):
    x = _special_grid()
    got = run_scalar(dev, prog, f"{name}_twin", x).astype(float)
    ref = globals()[name](x.astype(float))
    ok = ref > 1e-37  # relative accuracy is asked of normal results (Dawson below 1e-37 is its denormal argument)
    rel = np.abs(got[ok] - ref[ok]) / ref[ok]
    i = int(np.argmax(rel))
    assert rel[i] <= SPECIAL_REL, f"{name}: rel err {rel[i]:.3g} at x = {x[ok][i]!r}"
    assert np.all(np.isfinite(got))


def test_special_function_edges(dev, prog):
    x = np.array([0.0, np.inf, np.nan, 1e38, 3.4e38, 1e-45, -1.0, -0.5, -3.0], np.float32)
    e = run_scalar(dev, prog, "sf_erfcx_twin", x)
    d = run_scalar(dev, prog, "sf_dawson_twin", x)
    assert e[0] == 1.0 and e[1] == 0.0 and np.isnan(e[2])
    assert 0 < e[3] < 1e-38 and 0 <= e[4] < 1e-38 and e[5] == 1.0
    np.testing.assert_allclose(e[6:], erfcx(x[6:].astype(float)), rtol=1e-6)  # 2 e^{x^2} - erfcx(-x)
    assert d[0] == 0.0 and d[1] == 0.0 and np.isnan(d[2]) and d[5] == np.float32(1e-45)
    np.testing.assert_allclose(d[6:], dawsn(x[6:].astype(float)), rtol=SPECIAL_REL)  # odd


def test_ea_weights_grid(dev, prog):
    xy = grid_pairs()
    out = run_weights(dev, prog, xy)
    err = check_weights(out, xy, "grid")
    s = 0.5 * xy[:, 0].astype(float) + 0.5 * xy[:, 1].astype(float)
    print("\nea_weights max error per regime (PoCL, %d pairs):" % len(xy))
    for name, lo, hi in REGIMES:
        m = (s > lo) & (s <= hi) if lo > 0 else (s <= hi)
        print(f"  {name:7s} n={m.sum():6d} abs w_f {err['abs_wf'][m].max():.2e} w_b {err['abs_wb'][m].max():.2e}"
              f"  rel w_f {err['rel_wf'][m].max():.2e} w_b {err['rel_wb'][m].max():.2e}"
              f"  alpha rel {err['rel_alpha'][m].max():.2e}  |w_f+w_b-alpha|/alpha {err['sum_vs_alpha'][m].max():.2e}")
    # the opacity the weights imply is ea_alpha's, to a few ulps
    assert err["sum_vs_alpha"].max() <= 1e-6
    worst = max(err["rel_wf"].max(), err["rel_wb"].max())
    assert worst <= GUARD_REL, f"accuracy regressed: {worst:.3g} relative (was <= 4e-7)"


def test_ea_alpha_tiny(dev, prog):
    """1 - zeta by expm1: x = 1e-12 keeps full relative precision (1 - exp(-x) in float32 would give 0)."""
    x = np.array([[1e-12, 1e-12], [1e-12, 0.0], [0.0, 3e-30], [1e-45, 1e-45], [2e-38, 0.0]], np.float32)
    out = run_weights(dev, prog, x)
    ref = ea_alpha(x[:, 0].astype(float), x[:, 1].astype(float))
    np.testing.assert_allclose(out[:4, 2], ref[:4], rtol=ALPHA_REL)
    # thin pieces: w_f -> x_f/3 + x_b/6, w_b -> x_f/6 + x_b/3
    np.testing.assert_allclose(out[0, :2], [5e-13, 5e-13], rtol=1e-6)
    np.testing.assert_allclose(out[1, :2], [1e-12 / 3, 1e-12 / 6], rtol=1e-6)


def test_ea_weights_special_inputs(dev, prog):
    inf, nan = np.inf, np.nan
    xy = np.array([[inf, 0], [0, inf], [inf, inf], [1, inf], [inf, 1e-12], [0, 0], [3e38, 3e38], [3.4e38, 0],
                   [0, 3.4e38], [nan, 1], [1, nan]], np.float32)
    out = run_weights(dev, prog, xy)
    np.testing.assert_array_equal(out[:5, :3], np.tile([1.0, 0.0, 1.0], (5, 1)))
    np.testing.assert_array_equal(out[5, :3], [0.0, 0.0, 0.0])
    assert np.all(np.isfinite(out[6:9])) and np.all(out[6:9, 0] == 1.0) and np.all(out[6:9, 1] < 1e-19)
    assert np.all(np.isnan(out[9:, :3]))


def test_checker_rejects_wrong_weights(dev, prog):
    """The harness can fail: a 2e-5 relative error, or the textbook closed form used at small depth, is caught."""
    xy = grid_pairs()[::7]
    out = run_weights(dev, prog, xy)
    bad = out.copy()
    bad[:, 1] *= 1 - 2e-5
    with pytest.raises(AssertionError, match="(rel|abs)_wb"):
        check_weights(bad, xy, "perturbed")
    # float32 closed forms everywhere (no series, no quadrature): cancels for thin pieces
    x = xy.astype(np.float32)
    with np.errstate(all="ignore"):
        s = np.float32(0.5) * x[:, 0] + np.float32(0.5) * x[:, 1]
        zeta = np.exp(-s)
        psi = np.where(x[:, 0] == x[:, 1], -np.expm1(-x[:, 0]) / x[:, 0], np.float32(np.nan))
    naive = out.copy()
    m = (x[:, 0] == x[:, 1]) & (s > 0)
    naive[m, 0] = (np.float32(1) - psi[m]).astype(np.float32)
    naive[m, 1] = (psi[m] - zeta[m]).astype(np.float32)
    with pytest.raises(AssertionError):
        check_weights(naive, xy, "naive")


pos = st.one_of(st.just(0.0), st.floats(-12.0, 6.0).map(lambda e: float(np.float32(10.0**e))))
pair = st.one_of(
    st.tuples(pos, pos),
    # nearly equal ends, the closed forms' hardest case
    st.tuples(st.floats(-12.0, 6.0), st.integers(-64, 64)).map(
        lambda t: (float(np.float32(10.0 ** t[0])), float(np.float32(10.0 ** t[0] * (1 + t[1] * 2.0**-23))))),
    # thin-to-thick: one end near a regime boundary
    st.tuples(st.sampled_from([0.25, 1.0, 2.0]), st.floats(0.0, 1.0)).map(
        lambda t: (2 * t[0] * (1 - t[1]), 2 * t[0] * t[1])),
)


@settings(max_examples=10, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.lists(pair, min_size=200, max_size=200))
def test_ea_weights_hypothesis(dev, prog, pairs):
    """200 generated pairs per example, batched into one kernel launch."""
    xy = np.array(pairs, np.float32)
    check_weights(run_weights(dev, prog, xy), xy, "hypothesis")


@pytest.mark.slow
def test_cost_per_regime(dev, prog, capsys):
    """Device time per ea_weights call per regime, in units of one exp(-s) (the ea_weights_bench probe)."""
    import pyopencl as cl

    from vfray.kernels import kernel

    n, reps = 1 << 15, 200
    rng = np.random.default_rng(1)
    k = kernel(prog, "ea_weights_bench")
    bo = cl.Buffer(dev.context, cl.mem_flags.WRITE_ONLY, n * 4)

    def timed(xy, what):
        bx = cl.Buffer(dev.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=xy)
        best = np.inf
        for _ in range(5):
            ev = k(dev.queue, (n,), None, bx, bo, np.int32(reps), np.int32(what))
            ev.wait()
            best = min(best, (ev.profile.end - ev.profile.start) * 1e-9 / (n * reps))
        return best * 1e9

    rows = []
    for name, lo, hi, r in (("series", 1e-3, 0.24, (0, 1)), ("gauss6", 0.26, 0.99, (0, 1)),
                            ("gauss8", 1.01, 1.99, (0, 1)), ("closed inc", 3, 50, (0.55, 1)),
                            ("closed dec", 3, 50, (0, 0.45))):
        s = rng.uniform(lo, hi, n)
        u = rng.uniform(*r, n)
        xy = np.ascontiguousarray(np.stack([2 * s * (1 - u), 2 * s * u], 1), np.float32)
        t_exp, t_w, t_a = timed(xy, 1), timed(xy, 0), timed(xy, 2)
        rows.append((name, t_w, t_exp, t_a))
    with capsys.disabled():
        print(f"\nea_weights cost on {dev.name}:")
        for name, t_w, t_exp, t_a in rows:
            print(f"  {name:11s} {t_w:7.2f} ns/call = {t_w / t_exp:5.1f} exp(-s) ; ea_alpha {t_a:6.2f} ns")
    assert rows[0][1] < rows[1][1], "the series path should be the cheapest"
