"""Kernel routines of cl/vf_integrate.h and cl/vf_special.h against float64 NumPy/SciPy twins of the same names.

Each device test runs on both builds of tests/kernels/integrate_twin.cl: float32 and float64 (VF_DOUBLE).  The
float64 build is judged by the same twins where they are accurate enough (the weights: ~1e-15) and by mpmath
where they are not (SciPy's erfcx and dawsn err by up to ~6e-14 and ~1e-14, near -22 and below 0.2)."""

from __future__ import annotations

import dataclasses
import functools
import pathlib
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.special import dawsn, erfcx

KERNELS = pathlib.Path(__file__).resolve().parent / "kernels" / "integrate_twin.cl"
INTEGRATE_H = pathlib.Path(__file__).resolve().parent.parent / "cl" / "vf_integrate.h"

# float32 tolerances (README: What "exact" means); measured worst on PoCL (printed by test_ea_weights_grid with -s):
# 1.5e-7 abs, 3.8e-7 rel.
WEIGHT_ABS = 5e-7
WEIGHT_REL = 1e-5          # where the reference weight exceeds WEIGHT_REL_FLOOR
WEIGHT_REL_FLOOR = 1e-6
ALPHA_REL = 1e-6
SUM_ALPHA = 1e-6           # |w_f + w_b - ea_alpha| / ea_alpha: measured 2.8e-7
SPECIAL_REL = 2e-7
GUARD_REL = 2e-6           # regression guard on the grid: 5x the worst relative error measured on PoCL (3.8e-7)

# float64 (VF_DOUBLE) tolerances (the same section); measured worst on PoCL (the tests print them with -s).  Weights on
# the double grid against the float64 twin: 6.7e-16 abs, 2.1e-15 rel (w_b at (3.98, 8.9e-4), gauss12; the twin's
# own error there, 2.0e-15 against mpmath: the device is 2.2e-16 off; the float64 series below s = 1/32: 1.3e-15);
# against mpmath.quad directly
# (test_ea_weights_double_mpmath): 9.9e-16 rel, 2.2e-16 abs.  erfcx 4.6e-16 and Dawson 7.9e-16 relative against
# mpmath over the whole range (the dense --runslow sweep; the default grid: 4.3e-16, 6.4e-16).
WEIGHT_ABS_DOUBLE = 1e-15
WEIGHT_REL_DOUBLE = 1e-13  # where the reference weight exceeds WEIGHT_REL_FLOOR_DOUBLE (below: denormal products)
WEIGHT_REL_FLOOR_DOUBLE = 1e-300
ALPHA_REL_DOUBLE = 1e-15   # measured 2.0e-16 (-expm1, one rounding of s)
SUM_ALPHA_DOUBLE = 4e-15   # measured 5.1e-16
SPECIAL_REL_DOUBLE = 1e-14
GUARD_REL_DOUBLE = 1e-14   # regression guard on the grid: 5x the worst relative error measured on PoCL (2.1e-15)
TWIN_REL = 5e-15           # the float64 twin against mpmath.quad on MP_PAIRS: measured 1.8e-15 at (4, 0)
ERFC_REL_DOUBLE = 2e-15    # PoCL's built-in double erfc against mpmath on [0, 26.5]: measured 1.9e-16


@dataclasses.dataclass(frozen=True)
class Tol:
    weight_abs: float
    weight_rel: float
    weight_rel_floor: float
    alpha_rel: float
    sum_alpha: float
    special_rel: float
    guard_rel: float


TOL = {"float": Tol(WEIGHT_ABS, WEIGHT_REL, WEIGHT_REL_FLOOR, ALPHA_REL, SUM_ALPHA, SPECIAL_REL, GUARD_REL),
       "double": Tol(WEIGHT_ABS_DOUBLE, WEIGHT_REL_DOUBLE, WEIGHT_REL_FLOOR_DOUBLE, ALPHA_REL_DOUBLE, SUM_ALPHA_DOUBLE,
                     SPECIAL_REL_DOUBLE, GUARD_REL_DOUBLE)}
DTYPE = {"float": np.float32, "double": np.float64}
DEFINES = {"float": None, "double": {"VF_DOUBLE": True}}


def _header_defines(path=INTEGRATE_H):
    """{name: value} of the generated regime boundaries and node counts of cl/vf_integrate.h."""
    text = path.read_text(encoding="utf-8")
    return {m[1]: float(m[2].rstrip("f"))
            for m in re.finditer(r"^#define (EA_SD?_\w+|EA_GLD?\d_[SN]) ([-+0-9.e]+f?)", text, re.M)}


_EA = _header_defines()


def regimes(precision):
    """[(name, lo, hi)] of ea_weights' regimes by s = (x_f + x_b)/2, from the generated #defines."""
    d = _EA
    if precision == "float":
        return [("ultra", 0.0, d["EA_S_ULTRA"]), ("thin", d["EA_S_ULTRA"], d["EA_S_THIN"]),
                ("series", d["EA_S_THIN"], d["EA_S_POLY"]),
                (f"gauss{d['EA_GL0_N']:.0f}", d["EA_S_POLY"], d["EA_GL0_S"]),
                (f"gauss{d['EA_GL1_N']:.0f}", d["EA_GL0_S"], d["EA_GL1_S"]), ("closed", d["EA_GL1_S"], np.inf)]
    return [("ultra", 0.0, d["EA_SD_ULTRA"]), ("thin", d["EA_SD_ULTRA"], d["EA_SD_THIN"]),
            (f"gauss{d['EA_GLD0_N']:.0f}", d["EA_SD_THIN"], d["EA_GLD0_S"]),
            (f"gauss{d['EA_GLD1_N']:.0f}", d["EA_GLD0_S"], d["EA_GLD1_S"]), ("closed", d["EA_GLD1_S"], np.inf)]


def boundaries(precision):
    return [hi for _, _, hi in regimes(precision)[:-1]]


# ----------------------------------------------------------------------------- float64 twins

_GL_X, _GL_W = np.polynomial.legendre.leggauss(64)
_U, _W = (_GL_X + 1) / 2, _GL_W / 2


def sf_erfcx(x):
    return erfcx(np.asarray(x, float))


def sf_dawson(x):
    return dawsn(np.asarray(x, float))


def ea_alpha(x_f, x_b):
    """-expm1(-s), s = (x_f + x_b)/2 halved after the sum (the halves of two denormals may both round to 0)
    unless the sum overflows."""
    x_f, x_b = np.asarray(x_f, float), np.asarray(x_b, float)
    with np.errstate(over="ignore"):
        total = x_f + x_b
    return -np.expm1(-np.where(np.isinf(total), 0.5 * x_f + 0.5 * x_b, 0.5 * total))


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


# ----------------------------------------------------------------------------- mpmath references (float64 build)

MP_DPS = 20     # digits: the weights agree with 30 digits to 1e-21, the special functions to far better
MP_ASYM = 50.0  # |x| above: the asymptotic series in mpmath (next term < 1e-23 of the sum)


def _mp_asym(x, sign):
    """sum_n sign^n (2n-1)!! / (2x^2)^n to 10 terms (DLMF 7.12.1: x sqrt(pi) erfcx(x) with sign -1, 2y F(y) with
    +1); the terms fall by (2n+1)/(2x^2) <= 1/250 from x = MP_ASYM."""
    import mpmath as mp

    w, term, total = 1 / (2 * x * x), mp.mpf(1), mp.mpf(1)
    for n in range(1, 11):
        term *= sign * (2 * n - 1) * w
        total += term
    return total


def mp_erfcx(x):
    """exp(x^2) erfc(x) at MP_DPS digits, rounded to float64 (+inf past the float64 range)."""
    import mpmath as mp

    out = np.empty(np.shape(x))
    with mp.workdps(MP_DPS):
        for i, v in enumerate(np.asarray(x, float).ravel()):
            if np.isnan(v):
                out.flat[i] = np.nan
            elif v < -MP_ASYM:
                out.flat[i] = np.inf
            elif v > MP_ASYM:
                out.flat[i] = float(_mp_asym(mp.mpf(v), -1) / (mp.mpf(v) * mp.sqrt(mp.pi)))
            else:
                m = mp.mpf(v)
                out.flat[i] = float(mp.exp(m * m) * mp.erfc(m))
    return out


def mp_dawson(y):
    """Dawson's F(y) = (sqrt(pi)/2) exp(-y^2) erfi(y) at MP_DPS digits, rounded to float64."""
    import mpmath as mp

    out = np.empty(np.shape(y))
    with mp.workdps(MP_DPS):
        for i, v in enumerate(np.asarray(y, float).ravel()):
            a = abs(v)
            if np.isnan(v):
                r = np.nan
            elif a > MP_ASYM:
                r = float(_mp_asym(mp.mpf(a), 1) / (2 * mp.mpf(a)))
            else:
                m = mp.mpf(a)
                r = float(mp.sqrt(mp.pi) / 2 * mp.exp(-m * m) * mp.erfi(m))
            out.flat[i] = np.copysign(r, v)
    return out


def mp_weights(x_f, x_b):
    """(w_f, w_b) by mpmath.quad at MP_DPS digits, as float64: w_f = int (1 - e^-phi), w_b = int u phi' e^-phi.
    Each integrand is divided by the twin's value so quad's absolute tolerance acts as a relative one (the result
    does not depend on the twin), and the interval is cut at a thick piece's scales 1/x and 1/sqrt(x)."""
    import mpmath as mp

    with mp.workdps(MP_DPS):
        f, b = mp.mpf(float(x_f)), mp.mpf(float(x_b))
        m = max(f, b)
        cuts = [mp.mpf(0), mp.mpf(1)]
        if m > 1:
            cuts = sorted(set(cuts) | {c for c in (1 / m, 8 / m, 64 / m, 1 / mp.sqrt(m), 8 / mp.sqrt(m),
                                                   64 / mp.sqrt(m)) if c < 1})
        scale_f, scale_b = (max(float(w), 1e-300) for w in ea_weights(float(x_f), float(x_b)))

        def phi(u):
            return f * u + (b - f) * u * u / 2

        wf = mp.quad(lambda u: -mp.expm1(-phi(u)) / scale_f, cuts) * scale_f
        wb = mp.quad(lambda u: u * (f * (1 - u) + b * u) * mp.exp(-phi(u)) / scale_b, cuts) * scale_b
        return float(wf), float(wb)


E = 2.0**-52
# (x_f, x_b) for the mpmath checks: every regime of either build and its boundaries from both sides, s from
# 1e-300 to 1e30, nearly equal ends, one end 0.
MP_PAIRS = [(1e-300, 1e-300), (1e-300, 0.0), (0.0, 1e-300), (3e-200, 1e-200), (1e-12, 1e-12), (1e-12, 0.0),
            (0.0, 1e-8), (1e-5, 3e-5), (0.3, 0.01), (0.01, 0.3), (0.25, 0.25), (0.5, 0.0), (0.0, 0.5),
            (0.5 * (1 + E), 0.0), (0.0, 0.5 * (1 + E)), (1.0, 0.0), (0.0, 1.0), (1.0, 3.0), (3.0, 1.0), (4.0, 0.0),
            (0.0, 4.0), (4.0 * (1 + E), 0.0), (0.0, 4.0 * (1 + E)), (1.9, 2.1), (2.1, 1.9), (5.0, 5.0), (5.0, 5.000001),
            (5.0, 5.0 * (1 + E)), (5.0 * (1 + E), 5.0), (10.0, 0.0), (0.0, 10.0), (40.0, 45.0), (45.0, 40.0),
            (3.0, 30.0), (30.0, 3.0), (100.0, 1e-3), (1e-3, 100.0), (1e6, 1e-12), (1e-12, 1e6),
            (1e4, 1e4 * (1 + 1e-7)), (1e4 * (1 + 1e-7), 1e4), (1e30, 0.0), (0.0, 1e30), (1e30, 1e20), (1e20, 1e30),
            (1e30, 1e30 * (1 + E))]


@functools.lru_cache(maxsize=None)
def mp_pairs_reference():
    """MP_PAIRS and their mpmath weights, (N, 2) and (N, 2) float64 (computed once: ~2 s)."""
    xy = np.array(MP_PAIRS, float)
    return xy, np.array([mp_weights(x_f, x_b) for x_f, x_b in xy])


# ----------------------------------------------------------------------------- device

@dataclasses.dataclass(frozen=True)
class Twin:
    """integrate_twin.cl built in one precision: the program, its name ("float" or "double") and array dtype."""
    program: object
    precision: str

    @property
    def dtype(self):
        return DTYPE[self.precision]

    @property
    def tol(self) -> Tol:
        return TOL[self.precision]


def _build(dev, precision):
    from vfray.kernels import build

    return Twin(build(dev.context, KERNELS, DEFINES[precision]), precision)


@pytest.fixture(scope="module", params=list(DTYPE))
def prog(dev, request):
    """The twin kernels in each precision: tests taking `prog` run on the float32 and the float64 build."""
    return _build(dev, request.param)


@pytest.fixture(scope="module")
def prog64(dev):
    """The float64 build alone, for the checks that only it needs (mpmath references)."""
    return _build(dev, "double")


def _launch(dev, prog, name, x, out_shape, *scalars):
    import pyopencl as cl

    from vfray.kernels import kernel

    x = np.ascontiguousarray(x, prog.dtype)
    out = np.empty(out_shape, prog.dtype)
    mf = cl.mem_flags
    bx = cl.Buffer(dev.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=x)
    bo = cl.Buffer(dev.context, mf.WRITE_ONLY, max(out.nbytes, 4))
    ev = kernel(prog.program, name)(dev.queue, (out_shape[0],), None, bx, bo, *scalars)
    cl.enqueue_copy(dev.queue, out, bo, wait_for=[ev])
    return out, ev


def run_weights(dev, prog, xy):
    """ea_weights_twin on (N, 2) pairs -> (N, 4): w_f, w_b, ea_alpha, 0."""
    xy = np.asarray(xy, prog.dtype).reshape(-1, 2)
    return _launch(dev, prog, "ea_weights_twin", xy, (len(xy), 4))[0]


def run_scalar(dev, prog, name, x):
    x = np.asarray(x, prog.dtype).ravel()
    return _launch(dev, prog, name, x, (len(x),))[0]


# ----------------------------------------------------------------------------- checks

def weight_errors(out, xy, tol=TOL["float"], ref=None):
    """Per-pair errors of the device weights against the float64 twin, on the inputs the device saw (OUT's
    dtype), or against REF = (w_f, w_b) when given (the mpmath weights)."""
    xy = np.asarray(xy, out.dtype).astype(float)
    wf, wb = ea_weights(xy[:, 0], xy[:, 1]) if ref is None else ref
    alpha = ea_alpha(xy[:, 0], xy[:, 1])
    o = out.astype(float)
    with np.errstate(all="ignore"):
        def rel(got, ref):
            return np.where(ref > tol.weight_rel_floor, np.abs(got - ref) / ref, 0.0)

        return {
            "abs_wf": np.abs(o[:, 0] - wf), "abs_wb": np.abs(o[:, 1] - wb),
            "rel_wf": rel(o[:, 0], wf), "rel_wb": rel(o[:, 1], wb),
            "rel_alpha": np.where(alpha > 0, np.abs(o[:, 2] - alpha) / np.where(alpha > 0, alpha, 1), np.abs(o[:, 2])),
            # relative where ea_alpha is a normal number, in units of the smallest normal below
            "sum_vs_alpha": np.abs(o[:, 0] + o[:, 1] - o[:, 2]) / np.maximum(o[:, 2], np.finfo(out.dtype).tiny),
        }


def check_weights(out, xy, what="", tol=TOL["float"], ref=None):
    """Assert the accuracy and range requirements (TOL: the build's); returns the error arrays."""
    assert np.all(np.isfinite(out)), f"{what}: non-finite output at {np.asarray(xy)[~np.isfinite(out).all(1)][:5]}"
    wf, wb = out[:, 0], out[:, 1]
    assert np.all((wf >= 0) & (wf <= 1) & (wb >= 0) & (wb <= 1)), f"{what}: weight outside [0, 1]"
    assert np.all(wf + wb <= 1), f"{what}: w_f + w_b > 1"  # in the build's precision (OUT's dtype)
    err = weight_errors(out, xy, tol, ref)
    for key, lim in (("abs_wf", tol.weight_abs), ("abs_wb", tol.weight_abs), ("rel_wf", tol.weight_rel),
                     ("rel_wb", tol.weight_rel), ("rel_alpha", tol.alpha_rel), ("sum_vs_alpha", tol.sum_alpha)):
        i = int(np.argmax(err[key]))
        assert err[key][i] <= lim, (f"{what}: {key} = {err[key][i]:.3g} > {lim:g} "
                                    f"at (x_f, x_b) = {tuple(np.asarray(xy)[i])}, got {out[i]}")
    return err


def _strips(precision, eps):
    """Pairs across each regime boundary s_b: s = s_b (1 - 2 eps), s_b, s_b (1 + 2 eps), the split of s from
    all front to all back."""
    r = np.linspace(0, 1, 65)
    return [np.stack([2 * s * (1 - r), 2 * s * r], 1)
            for sb in boundaries(precision) for s in (sb * (1 - 2 * eps), sb, sb * (1 + 2 * eps))]


def grid_pairs(precision="float"):
    """float: {0} U log-spaced [1e-12, 1e6], all ordered pairs; double: {0} U log-spaced [1e-300, 1e30] and
    [1e-4, 1e2] (the regimes, denser).  Then equal and nearly equal pairs (1 + k ulp, both orders) and strips
    across the regime boundaries, in the build's dtype."""
    dt = DTYPE[precision]
    if precision == "float":
        v = np.concatenate([[0.0], np.logspace(-12, 6, 145)])
        base, eps, ks = np.logspace(-12, 6, 500), 2.0**-23, (1, 2, 5, 64, 1e3, 1e5)
    else:
        v = np.concatenate([[0.0], np.logspace(-300, 30, 166), np.logspace(-4, 2, 121)])
        base, eps, ks = np.logspace(-300, 30, 1000), 2.0**-52, (1, 2, 5, 64, 1e3, 1e5, 1e8)
    v, base = v.astype(dt), base.astype(dt)
    XF, XB = np.meshgrid(v, v)
    parts = [np.stack([XF.ravel(), XB.ravel()], 1), np.stack([base, base], 1)]
    for k in ks:
        near = (base.astype(float) * (1 + k * eps)).astype(dt)
        parts += [np.stack([base, near], 1), np.stack([near, base], 1)]
    parts += _strips(precision, eps)
    return np.concatenate(parts).astype(dt)


def report_regimes(err, xy, precision, what):
    s = 0.5 * xy[:, 0].astype(float) + 0.5 * xy[:, 1].astype(float)
    print(f"\nea_weights max error per regime ({precision}, {what}, {len(xy)} pairs):")
    for name, lo, hi in regimes(precision):
        m = (s > lo) & (s <= hi) if lo > 0 else (s <= hi)
        if m.any():
            print(f"  {name:7s} n={m.sum():6d} abs w_f {err['abs_wf'][m].max():.2e} w_b {err['abs_wb'][m].max():.2e}"
                  f"  rel w_f {err['rel_wf'][m].max():.2e} w_b {err['rel_wb'][m].max():.2e}"
                  f"  alpha rel {err['rel_alpha'][m].max():.2e}"
                  f"  |w_f+w_b-alpha|/alpha {err['sum_vs_alpha'][m].max():.2e}")


# ----------------------------------------------------------------------------- tests

def test_twin_matches_mpmath():
    """The float64 twin itself against mpmath.quad in every regime and extreme (MP_PAIRS): it judges the float64
    build's weights on the grid, so it must be far inside WEIGHT_REL_DOUBLE."""
    xy, ref = mp_pairs_reference()
    wf, wb = ea_weights(xy[:, 0], xy[:, 1])
    rel = np.maximum(np.abs(wf - ref[:, 0]) / ref[:, 0], np.abs(wb - ref[:, 1]) / ref[:, 1])
    i = int(np.argmax(rel))
    print(f"\nfloat64 twin against mpmath.quad: worst rel {rel[i]:.2e} at {tuple(xy[i])}")
    assert rel[i] <= TWIN_REL, (tuple(xy[i]), (wf[i], wb[i]), tuple(ref[i]))


def test_ea_weights_double_mpmath(dev, prog64):
    """The float64 build's weights against mpmath.quad directly (no float64 twin in between)."""
    xy, ref = mp_pairs_reference()
    out = run_weights(dev, prog64, xy)
    err = check_weights(out, xy, "mpmath", prog64.tol, (ref[:, 0], ref[:, 1]))
    worst = max(err["rel_wf"].max(), err["rel_wb"].max())
    i = int(np.argmax(np.maximum(err["rel_wf"], err["rel_wb"])))
    print(f"\nfloat64 ea_weights against mpmath.quad: worst rel {worst:.2e} at {tuple(xy[i])}, "
          f"abs {max(err['abs_wf'].max(), err['abs_wb'].max()):.2e}")
    assert worst <= GUARD_REL_DOUBLE, f"accuracy regressed: {worst:.3g} relative at {tuple(xy[i])}"


def _ulp_steps(points, k=3):
    """Each point and its k neighbours below and above (the float64 ranges' ends, from both sides)."""
    out = []
    for p in points:
        lo = hi = np.float64(p)
        out.append(lo)
        for _ in range(k):
            lo, hi = np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)
            out += [lo, hi]
    return np.array(out)


def _special_grid(precision):
    """float: [0, 12] dense, 1e-38..1e30, the float32 pieces' ends.  double: [0, 27] every 0.025, 1e-300..1e300,
    the float64 ranges' ends 0.2, 10, 20 (and float32's) each +- 3 ulps, the overflow of erfcx(-x) at 26.63, the
    denormals and the largest double; then all of it negated."""
    if precision == "float":
        return np.concatenate([np.linspace(0, 12, 120001), np.logspace(-38, 30, 6801),
                               [3.9999998, 4.0, 4.0000005, 0.4999999, 0.5, 5.0, 4.9999995]]).astype(np.float32)
    pos = np.concatenate([np.linspace(0, 27, 1081), np.logspace(-300, 300, 601),
                          _ulp_steps([0.2, 10.0, 20.0, 0.5, 4.0, 5.0, 26.628, 26.629]),
                          [5e-324, 1e-320, np.finfo(float).tiny, np.finfo(float).max]])
    return np.concatenate([pos, -pos[pos > 0]])


def special_reference(name, x, precision):
    """The judge of sf_erfcx / sf_dawson: the SciPy twin for float32, mpmath for float64 (SciPy's own float64
    errors reach 6e-14 for erfcx near -22, 1.4e-14 for dawsn below 0.2)."""
    if precision == "float":
        return globals()[name](np.asarray(x, float))
    return {"sf_erfcx": mp_erfcx, "sf_dawson": mp_dawson}[name](x)


def special_errors(got, ref, precision):
    """Relative error where the reference is a normal number (float32: above 1e-37, Dawson of a denormal
    argument is its argument), absolute in units of the smallest denormal below that in float64; infinite
    references must be met exactly."""
    got, ref = np.asarray(got, float), np.asarray(ref, float)
    fin = np.isfinite(ref)
    assert np.array_equal(got[~fin & ~np.isnan(ref)], ref[~fin & ~np.isnan(ref)]), "infinite results differ"
    assert np.all(np.isnan(got[np.isnan(ref)])), "NaN in, NaN out"
    assert np.all(np.isfinite(got[fin])), "a finite reference got a non-finite result"
    floor = 1e-37 if precision == "float" else np.finfo(float).tiny
    ok = fin & (np.abs(ref) > floor)
    rel = np.zeros_like(ref)
    rel[ok] = np.abs(got[ok] - ref[ok]) / np.abs(ref[ok])
    sub = fin & ~ok
    if precision == "double":  # subnormal results: within 2 of the smallest denormal (one rounding there)
        assert np.all(np.abs(got[sub] - ref[sub]) <= 2 * 2.0**-1074), "subnormal result off by more than 2 ulp"
    return rel


@pytest.mark.parametrize("name", ["sf_erfcx", "sf_dawson"])
def test_special_functions(dev, prog, name):
    x = _special_grid(prog.precision)
    got = run_scalar(dev, prog, f"{name}_twin", x)
    rel = special_errors(got, special_reference(name, x, prog.precision), prog.precision)
    i = int(np.argmax(rel))
    print(f"\n{name} ({prog.precision}, {len(x)} points): worst rel {rel[i]:.2e} at x = {x[i]!r}")
    assert rel[i] <= prog.tol.special_rel, f"{name}: rel err {rel[i]:.3g} at x = {x[i]!r}"


def test_special_function_edges(dev, prog):
    dt = prog.dtype
    big, den = np.finfo(dt).max, np.finfo(dt).smallest_subnormal
    huge = {"float": 1e38, "double": 1e300}[prog.precision]
    x = np.array([0.0, np.inf, np.nan, huge, big, den, -1.0, -0.5, -3.0, -0.0, -np.inf], dt)
    e = run_scalar(dev, prog, "sf_erfcx_twin", x).astype(float)
    d = run_scalar(dev, prog, "sf_dawson_twin", x).astype(float)
    rtol, tiny = prog.tol.special_rel, np.finfo(dt).tiny
    assert e[0] == 1.0 and e[1] == 0.0 and np.isnan(e[2]) and e[5] == 1.0 and e[9] == 1.0 and e[10] == np.inf
    # x erfcx(x) -> 1/sqrt(pi), F(y) -> 1/(2y): to the normal range's end, then denormal (or 0)
    assert abs(e[3] - 1 / (float(x[3]) * np.sqrt(np.pi))) <= rtol * e[3] + 2 * float(den)
    assert abs(d[3] - 0.5 / float(x[3])) <= rtol * d[3] + 2 * float(den)
    assert 0 <= e[4] < tiny and 0 <= d[4] < tiny
    # 2 e^{x^2} - erfcx(-x): float32's exp(x*x) carries the rounding of x^2 (1e-6), float64 splits it exactly
    np.testing.assert_allclose(e[6:9], mp_erfcx(x[6:9]), rtol={"float": 1e-6, "double": rtol}[prog.precision])
    assert d[0] == 0.0 and d[1] == 0.0 and np.isnan(d[2]) and d[5] == float(den)
    assert d[9] == 0.0 and np.signbit(d[9]) and d[10] == 0.0 and np.signbit(d[10])  # odd: -0 and -inf give -0
    np.testing.assert_allclose(d[6:9], mp_dawson(x[6:9]), rtol=rtol)


def test_special_function_edges_double(dev, prog64):
    """float64: erfcx(x) ~ 2 e^{x^2} overflows to +inf below -26.6287 (erfcx(-26.628) = 1.73e308 is finite);
    the float64 ranges meet continuously; Dawson stays odd to the last bit."""
    x = np.array([-26.628, -26.629, -27.0, -1e10, -1e200, -1.7e308], float)
    e = run_scalar(dev, prog64, "sf_erfcx_twin", x)
    assert np.isfinite(e[0]) and abs(e[0] / mp_erfcx(x[:1])[0] - 1) <= SPECIAL_REL_DOUBLE
    assert np.all(e[1:] == np.inf)
    y = _ulp_steps([0.2, 10.0, 20.0], 40)
    for name in ("sf_erfcx", "sf_dawson"):
        got = run_scalar(dev, prog64, f"{name}_twin", y)
        ref = special_reference(name, y, "double")
        rel = np.abs(got - ref) / ref
        assert rel.max() <= SPECIAL_REL_DOUBLE, (name, y[np.argmax(rel)], rel.max())
    y = np.concatenate([np.logspace(-300, 300, 301), np.linspace(0.01, 30, 300)])
    np.testing.assert_array_equal(run_scalar(dev, prog64, "sf_dawson_twin", -y),
                                  -run_scalar(dev, prog64, "sf_dawson_twin", y))


def test_builtin_erfc_double(dev, prog64):
    """sf_erfcx's float64 path below 20 rests on the device's erfc (OpenCL allows 16 ulps): checked against mpmath
    on [0, 27] (relative while erfc(x) is normal, up to 26.55; SciPy's erfc errs by up to 6e-14 here itself)."""
    import mpmath as mp

    x = np.concatenate([np.linspace(0, 27, 541), _ulp_steps([0.5, 0.84375, 1.25, 2.857, 6.0, 26.5], 1)])
    got = run_scalar(dev, prog64, "erfc_builtin_twin", x)
    with mp.workdps(MP_DPS):
        ref = np.array([float(mp.erfc(mp.mpf(v))) for v in x])
    ok = ref > np.finfo(float).tiny
    rel = np.abs(got[ok] - ref[ok]) / ref[ok]
    print(f"\nbuilt-in double erfc against mpmath: worst rel {rel.max():.2e} at x = {x[ok][np.argmax(rel)]!r}")
    assert rel.max() <= ERFC_REL_DOUBLE, f"erfc rel err {rel.max():.3g} at x = {x[ok][np.argmax(rel)]!r}"
    assert np.all(np.abs(got[~ok] - ref[~ok]) <= 2 * 2.0**-1074)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sf_erfcx", "sf_dawson"])
def test_special_functions_dense_double(dev, prog64, name):
    """A dense float64 sweep against mpmath: [-27, 27] every 0.002 and 4000 random log-spaced magnitudes."""
    rng = np.random.default_rng(7)
    mag = 10.0 ** rng.uniform(-300, 300, 4000)
    x = np.concatenate([np.linspace(-27, 27, 27001), mag, -mag])
    got = run_scalar(dev, prog64, f"{name}_twin", x)
    rel = special_errors(got, special_reference(name, x, "double"), "double")
    i = int(np.argmax(rel))
    print(f"\n{name} (double, dense, {len(x)} points): worst rel {rel[i]:.2e} at x = {x[i]!r}")
    assert rel[i] <= SPECIAL_REL_DOUBLE


def test_ea_weights_grid(dev, prog):
    xy = grid_pairs(prog.precision)
    out = run_weights(dev, prog, xy)
    err = check_weights(out, xy, "grid", prog.tol)
    report_regimes(err, xy, prog.precision, "the float64 twin")
    worst = max(err["rel_wf"].max(), err["rel_wb"].max())
    assert worst <= prog.tol.guard_rel, f"accuracy regressed: {worst:.3g} relative (guard {prog.tol.guard_rel:g})"


def test_ea_alpha_tiny(dev, prog):
    """1 - zeta by expm1: tiny depths keep full relative precision (1 - exp(-x) would give 0); the thinnest
    pieces' weights are x_f/3 + x_b/6 and x_f/6 + x_b/3."""
    t, den, rtol_thin = {"float": (1e-12, 1e-45, 1e-6), "double": (1e-100, 5e-324, 4e-15)}[prog.precision]
    x = np.array([[t, t], [t, 0.0], [0.0, 3e-30 if prog.precision == "float" else 3e-300], [den, den],
                  [np.finfo(prog.dtype).tiny * 1.5, 0.0]], prog.dtype)
    out = run_weights(dev, prog, x)
    ref = ea_alpha(x[:, 0].astype(float), x[:, 1].astype(float))
    np.testing.assert_allclose(out[:4, 2], ref[:4], rtol=prog.tol.alpha_rel)
    np.testing.assert_allclose(out[0, :2], [t / 2, t / 2], rtol=rtol_thin)
    np.testing.assert_allclose(out[1, :2], [t / 3, t / 6], rtol=rtol_thin)


def test_ea_weights_special_inputs(dev, prog):
    inf, nan = np.inf, np.nan
    big = np.finfo(prog.dtype).max
    tiny = {"float": 1e-12, "double": 1e-300}[prog.precision]
    xy = np.array([[inf, 0], [0, inf], [inf, inf], [1, inf], [inf, tiny], [0, 0], [0.9 * big, 0.9 * big], [big, 0],
                   [0, big], [nan, 1], [1, nan]], prog.dtype)
    out = run_weights(dev, prog, xy)
    np.testing.assert_array_equal(out[:5, :3], np.tile([1.0, 0.0, 1.0], (5, 1)))
    np.testing.assert_array_equal(out[5, :3], [0.0, 0.0, 0.0])
    # opaque at the front: w_b ~ sqrt(pi / (2 x_b)) at most (the largest front-clear piece)
    assert np.all(np.isfinite(out[6:9])) and np.all(out[6:9, 0] == 1.0) and np.all(out[6:9, 1] < 2 / np.sqrt(big))
    assert np.all(np.isnan(out[9:, :3]))


def test_checker_rejects_wrong_weights(dev, prog):
    """The harness can fail: a relative error of twice the tolerance, or the textbook closed form used at small
    depth, is caught."""
    xy = grid_pairs(prog.precision)[::7]
    out = run_weights(dev, prog, xy)
    bad = out.copy()
    bad[:, 1] *= 1 - 2 * prog.tol.weight_rel
    with pytest.raises(AssertionError, match="(rel|abs)_wb"):
        check_weights(bad, xy, "perturbed", prog.tol)
    # closed forms everywhere in the build's precision (no series, no quadrature): cancels for thin pieces
    x = xy.astype(prog.dtype)
    half, one = prog.dtype(0.5), prog.dtype(1)
    with np.errstate(all="ignore"):
        s = half * x[:, 0] + half * x[:, 1]
        zeta = np.exp(-s)
        psi = np.where(x[:, 0] == x[:, 1], -np.expm1(-x[:, 0]) / x[:, 0], prog.dtype(np.nan))
    naive = out.copy()
    m = (x[:, 0] == x[:, 1]) & (s > 0)
    naive[m, 0] = (one - psi[m]).astype(prog.dtype)
    naive[m, 1] = (psi[m] - zeta[m]).astype(prog.dtype)
    with pytest.raises(AssertionError):
        check_weights(naive, xy, "naive", prog.tol)


pos = st.one_of(st.just(0.0), st.floats(-12.0, 6.0).map(lambda e: float(np.float32(10.0**e))))
PAIR = {
    "float": st.one_of(
        st.tuples(pos, pos),
        # nearly equal ends, the closed forms' hardest case
        st.tuples(st.floats(-12.0, 6.0), st.integers(-64, 64)).map(
            lambda t: (float(np.float32(10.0 ** t[0])), float(np.float32(10.0 ** t[0] * (1 + t[1] * 2.0**-23))))),
        # thin-to-thick: one end near a regime boundary
        st.tuples(st.sampled_from([0.25, 1.0, 2.0]), st.floats(0.0, 1.0)).map(
            lambda t: (2 * t[0] * (1 - t[1]), 2 * t[0] * t[1])),
    ),
    "double": st.one_of(
        st.tuples(*[st.one_of(st.just(0.0), st.floats(-300.0, 30.0).map(lambda e: 10.0**e))] * 2),
        st.tuples(st.floats(-300.0, 30.0), st.integers(-64, 64)).map(
            lambda t: (10.0 ** t[0], 10.0 ** t[0] * (1 + t[1] * 2.0**-52))),
        st.tuples(st.sampled_from(boundaries("double")), st.floats(0.0, 1.0)).map(
            lambda t: (2 * t[0] * (1 - t[1]), 2 * t[0] * t[1])),
        # any double up to 1e30: denormals, exact boundaries, whatever Hypothesis finds
        st.tuples(*[st.floats(0.0, 1e30)] * 2),
    ),
}


@settings(max_examples=10, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_ea_weights_hypothesis(dev, prog, data):
    """200 generated pairs per example, batched into one kernel launch."""
    xy = np.array(data.draw(st.lists(PAIR[prog.precision], min_size=200, max_size=200)), prog.dtype)
    check_weights(run_weights(dev, prog, xy), xy, "hypothesis", prog.tol)


@pytest.mark.slow
def test_cost_per_regime(dev, prog, capsys):
    """Device time per ea_weights call per regime, in units of one exp(-s) (the ea_weights_bench probe)."""
    import pyopencl as cl

    from vfray.kernels import kernel

    n, reps = 1 << 15, 200
    rng = np.random.default_rng(1)
    k = kernel(prog.program, "ea_weights_bench")
    bo = cl.Buffer(dev.context, cl.mem_flags.WRITE_ONLY, n * np.dtype(prog.dtype).itemsize)

    def timed(xy, what):
        bx = cl.Buffer(dev.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=xy)
        best = np.inf
        for _ in range(5):
            ev = k(dev.queue, (n,), None, bx, bo, np.int32(reps), np.int32(what))
            ev.wait()
            best = min(best, (ev.profile.end - ev.profile.start) * 1e-9 / (n * reps))
        return best * 1e9

    if prog.precision == "float":
        cases = [("series", 1e-3, 0.24), ("gauss6", 0.26, 0.99), ("gauss8", 1.01, 1.99)]
    else:
        (g0, _, s0), (g1, _, _) = regimes("double")[:2]
        cases = [(g0, 1e-3, 0.96 * s0), (g1, 1.04 * s0, 1.99)]
    rows = []
    for name, lo, hi, r in [(*c, (0, 1)) for c in cases] + [("closed inc", 3, 50, (0.55, 1)),
                                                              ("closed dec", 3, 50, (0, 0.45))]:
        s = rng.uniform(lo, hi, n)
        u = rng.uniform(*r, n)
        xy = np.ascontiguousarray(np.stack([2 * s * (1 - u), 2 * s * u], 1), prog.dtype)
        t_exp, t_w, t_a = timed(xy, 1), timed(xy, 0), timed(xy, 2)
        rows.append((name, t_w, t_exp, t_a))
    with capsys.disabled():
        print(f"\nea_weights cost ({prog.precision}) on {dev.name}:")
        for name, t_w, t_exp, t_a in rows:
            print(f"  {name:11s} {t_w:7.2f} ns/call = {t_w / t_exp:5.1f} exp(-s) ; ea_alpha {t_a:6.2f} ns")
    assert rows[0][1] < rows[1][1], "the thinnest pieces' path should be the cheapest"
