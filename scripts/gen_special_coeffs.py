"""Generate the float32 (and float64) coefficient tables of cl/vf_special.h (erfcx, Dawson) and cl/vf_integrate.h (small-depth series, Gauss-Legendre nodes).

Everything is fitted or derived in float64 (scipy / exact rationals) and rounded once to float32.
Each table replaces the text between its `BEGIN GENERATED <name>` and `END GENERATED <name>` markers.

    python scripts/gen_special_coeffs.py            # rewrite the headers
    python scripts/gen_special_coeffs.py --check    # exit 1 if the headers differ from a fresh generation
    python scripts/gen_special_coeffs.py --report   # also print the float64 approximation errors
"""  # noqa: E501 (the first line is the --help description)

from __future__ import annotations

import argparse
import pathlib
import re
import sys
from fractions import Fraction
from math import comb, factorial

import numpy as np
from numpy.polynomial import Polynomial
from scipy.special import dawsn, erfcx

CL = pathlib.Path(__file__).resolve().parent.parent / "cl"

# Layout of the special-function tables (mirrored by the #defines emitted below).
H = 0.5                  # piece width in x for erfcx and Dawson
ERFCX_X_ASYM = 4.0       # erfcx: pieces on [0, 4), x*erfcx(x) = h(1/x^2) above
ERFCX_DEG, ERFCX_ASYM_DEG = 7, 5
DAW_Y_SMALL = 0.5        # Dawson: F(y) = y (1 + y^2 Q(y^2)) below 0.5
DAW_Y_ASYM = 5.0         # pieces on [0.5, 5), y*F(y) = q(1/y^2) above
DAW_DEG, DAW_SMALL_DEG, DAW_ASYM_DEG = 7, 4, 5

# ea_weights regimes by s = (x_f + x_b)/2 (see the measured errors in tests/test_integrate.py).
EA_S_POLY = 0.25          # bivariate Taylor series, no transcendental call
EA_S_THIN = 1.0 / 32.0    # a shorter series for the thin pieces most cell steps are (about 3x fewer terms)
EA_S_ULTRA = 1.0 / 256.0  # shorter still: the faint pieces of the low-extinction body (most steps of a frame)
EA_SERIES_TOL = 1e-8     # drop a series term whose largest relative contribution at s = EA_S_POLY is below this
EA_GAUSS = ((1.0, 6), (2.0, 8))  # (upper s, Gauss-Legendre node count); closed forms above
# float64 builds (cl/vf_real.h VF_DOUBLE): the series truncated for float64 to s = 1/32 (EA_SERIES_DOUBLE, below),
# then Gauss-Legendre to s = 2.
# The rule's truncation is worst with one end clear (x_b = 0: phi'' = -x_f = -2s, the integrand grows like
# e^(s u^2)), not at x_f = x_b; measured against mpmath.quad (relative, worst over the split of s):
#   nodes  s = 1/8    1/4      1/2      1        2
#     6    1.8e-13  7.5e-12  3.6e-10  2.1e-08  1.5e-06
#     8    3.0e-19  5.2e-17  1.1e-14  2.9e-12  1.0e-09
#    10    2.8e-25  2.1e-22  1.9e-19  2.2e-16  3.6e-13
#    12    1.7e-31  5.3e-28  2.1e-24  1.1e-20  8.0e-17
# so 8 nodes to s = 1/4 and 12 to s = 2 keep it below 1e-16 (6 to 1/2 and 10 to 2 left 3.6e-10 and 3.6e-13).
EA_GAUSS_DOUBLE = ((0.25, 8), (2.0, 12))
# and below them series truncated for float64, for the thin and the faint pieces most steps are
EA_SERIES_DOUBLE = ((1.0 / 256.0, "_ultra"), (1.0 / 32.0, "_thin"))
EA_SERIES_TOL_DOUBLE = 1e-17


def f32(v: float) -> str:
    """A float32 literal that round-trips (9 significant digits)."""
    x = np.float32(v)
    if x == 0:
        return "0.0f"
    return f"{float(x):.9e}f"


def f64(v: float) -> str:
    """A float64 literal that round-trips (17 significant digits)."""
    return f"{float(v):.17e}"


def split_hi_lo(v: float) -> tuple[float, float]:
    """v = hi + lo with hi = float32(v): the constant term is carried to ~2^-48
    so Horner's last add is the only rounding."""
    hi = float(np.float32(v))
    return hi, float(np.float32(v - hi))


def fit_poly(f, lo: float, hi: float, deg: int, centre: float):
    """Near-minimax fit of f on [lo, hi] in powers of x - centre:
    least squares on Chebyshev points, weighted by 1/f (relative)."""
    k = np.arange(16 * deg + 16)
    x = lo + (hi - lo) * (np.cos(np.pi * (k + 0.5) / len(k)) + 1) / 2
    y = f(x)
    p = Polynomial.fit(x - centre, y, deg, w=1 / np.abs(y))
    c = p.convert(domain=[-1, 1], window=[-1, 1]).coef
    xs = np.linspace(lo, hi, 4001)
    err = np.max(np.abs(np.polyval(c[::-1], xs - centre) / f(xs) - 1))
    return c, err


def _erfcx_asym(w):
    x = 1 / np.sqrt(w)
    return x * erfcx(x)


def _daw_asym(w):
    y = 1 / np.sqrt(w)
    return y * dawsn(y)


def _daw_small(z):
    y = np.sqrt(z)
    return np.where(z > 0, (dawsn(y) / np.where(y > 0, y, 1) - 1) / np.where(z > 0, z, 1), -2.0 / 3.0)


def special_tables(report: list) -> dict[str, str]:
    out = {}
    # --- erfcx: pieces of width H, each a polynomial in t = x - centre, constant term split hi/lo.
    rows, worst = [], 0.0
    n_e = int(round(ERFCX_X_ASYM / H))
    for i in range(n_e):
        lo = i * H
        c, e = fit_poly(erfcx, lo, lo + H, ERFCX_DEG, lo + H / 2)
        worst = max(worst, e)
        hi0, lo0 = split_hi_lo(c[0])
        rows.append([hi0, lo0, *c[1:]])
    report.append(f"erfcx pieces [0,{ERFCX_X_ASYM}) deg {ERFCX_DEG}: max rel approx err {worst:.2e}")
    # the tail's constant is pinned to 1/sqrt(pi) at w = 0 (x -> inf)
    ca = _pinned(_erfcx_asym, 1 / ERFCX_X_ASYM**2, ERFCX_ASYM_DEG, 1 / np.sqrt(np.pi))
    report.append(f"erfcx tail x>={ERFCX_X_ASYM} deg {ERFCX_ASYM_DEG} in 1/x^2: "
                  f"max rel approx err {_tail_err(_erfcx_asym, ca, 1 / ERFCX_X_ASYM**2):.2e}")
    hi0, lo0 = split_hi_lo(ca[0])
    lines = [
        f"#define SF_ERFCX_NPIECE {n_e}      /* pieces of width {H} on [0, {ERFCX_X_ASYM:g}) */",
        f"#define SF_ERFCX_X_ASYM {f32(ERFCX_X_ASYM)}",
        f"#define SF_ERFCX_DEG {ERFCX_DEG}",
        f"#define SF_ERFCX_TAIL_DEG {ERFCX_ASYM_DEG}",
        f"/* row i: erfcx(x) on [{H}i, {H}(i+1)) = c0_hi + (c0_lo + t (c1 + t (c2 + ... c{ERFCX_DEG}))), "
        f"t = x - {H}(i + 1/2) */",
        f"__constant float SF_ERFCX_PIECE[{n_e}][{ERFCX_DEG + 2}] = {{",
        *[_row(r) for r in rows],
        "};",
        f"/* x >= {ERFCX_X_ASYM:g}: x erfcx(x) = h(w), w = 1/x^2, h(0) = 1/sqrt(pi); "
        f"layout c0_hi, c0_lo, c1..c{ERFCX_ASYM_DEG} */",
        f"__constant float SF_ERFCX_TAIL[{ERFCX_ASYM_DEG + 2}] = {{{', '.join(f32(v) for v in [hi0, lo0, *ca[1:]])}}};",
    ]
    out["erfcx"] = "\n".join(lines)

    # --- Dawson: small y (odd series), pieces, tail.
    cs = _fit_small_dawson(report)
    rows, worst = [], 0.0
    n_d = int(round((DAW_Y_ASYM - DAW_Y_SMALL) / H))
    for i in range(n_d):
        lo = DAW_Y_SMALL + i * H
        c, e = fit_poly(dawsn, lo, lo + H, DAW_DEG, lo + H / 2)
        worst = max(worst, e)
        hi0, lo0 = split_hi_lo(c[0])
        rows.append([hi0, lo0, *c[1:]])
    report.append(f"dawson pieces [{DAW_Y_SMALL},{DAW_Y_ASYM}) deg {DAW_DEG}: max rel approx err {worst:.2e}")
    cq = _pinned(_daw_asym, 1 / DAW_Y_ASYM**2, DAW_ASYM_DEG, 0.5)
    report.append(f"dawson tail y>={DAW_Y_ASYM} deg {DAW_ASYM_DEG} in 1/y^2: "
                  f"max rel approx err {_tail_err(_daw_asym, cq, 1 / DAW_Y_ASYM**2):.2e}")
    lines = [
        f"#define SF_DAW_Y_SMALL {f32(DAW_Y_SMALL)}",
        f"#define SF_DAW_NPIECE {n_d}        /* pieces of width {H} on [{DAW_Y_SMALL}, {DAW_Y_ASYM:g}) */",
        f"#define SF_DAW_Y_ASYM {f32(DAW_Y_ASYM)}",
        f"#define SF_DAW_SMALL_N {DAW_SMALL_DEG}",
        f"#define SF_DAW_DEG {DAW_DEG}",
        f"#define SF_DAW_TAIL_DEG {DAW_ASYM_DEG}",
        f"/* y < {DAW_Y_SMALL}: F(y) = y + y z Q(z), z = y^2, Q(0) = -2/3 (Taylor: F = y - 2y^3/3 + 4y^5/15 - ...) */",
        f"__constant float SF_DAW_SMALL[{DAW_SMALL_DEG}] = {{{', '.join(f32(v) for v in cs)}}};",
        f"/* row i: F(y) on [{DAW_Y_SMALL} + {H}i, {DAW_Y_SMALL} + {H}(i+1)), same layout as SF_ERFCX_PIECE */",
        f"__constant float SF_DAW_PIECE[{n_d}][{DAW_DEG + 2}] = {{",
        *[_row(r) for r in rows],
        "};",
        f"/* y >= {DAW_Y_ASYM:g}: y F(y) = q(w), w = 1/y^2, q(0) = 1/2 exactly; layout c0, c1..c{DAW_ASYM_DEG} */",
        f"__constant float SF_DAW_TAIL[{DAW_ASYM_DEG + 1}] = {{{', '.join(f32(v) for v in cq)}}};",
    ]
    out["dawson"] = "\n".join(lines)
    return out


def _row(r) -> str:
    return "    {" + ", ".join(f32(v) for v in r) + "},"


def _pinned(f, wmax: float, deg: int, c0: float):
    """Fit (f(w) - c0)/w by a polynomial of degree deg-1 on (0, wmax]: the tail is exact at w = 0 (x = inf)."""
    k = np.arange(16 * deg + 16)
    w = wmax * (np.cos(np.pi * (k + 0.5) / len(k)) + 1) / 2
    w = w[w > 0]
    y = f(w)
    g = (y - c0) / w
    p = Polynomial.fit(w, g, deg - 1, w=np.abs(w / y))
    return np.concatenate([[c0], p.convert(domain=[-1, 1], window=[-1, 1]).coef])


def _tail_err(f, c, wmax: float) -> float:
    w = np.concatenate([np.linspace(1e-12, wmax, 4001), np.logspace(-30, np.log10(wmax), 400)])
    return float(np.max(np.abs(np.polyval(c[::-1], w) / f(w) - 1)))


def _fit_small_dawson(report: list):
    """Q(z) = (F(sqrt z)/sqrt z - 1)/z on [0, 1/4]; relative error of F is z Q error / 1."""
    zmax = DAW_Y_SMALL**2
    k = np.arange(64)
    z = zmax * (np.cos(np.pi * (k + 0.5) / len(k)) + 1) / 2
    p = Polynomial.fit(z, _daw_small(z), DAW_SMALL_DEG - 1, w=z)  # F's relative error is z times Q's
    c = p.convert(domain=[-1, 1], window=[-1, 1]).coef
    ys = np.linspace(1e-6, DAW_Y_SMALL, 4001)
    zs = ys * ys
    err = np.max(np.abs(ys * (1 + zs * np.polyval(c[::-1], zs)) / dawsn(ys) - 1))
    report.append(f"dawson small y<{DAW_Y_SMALL} deg {DAW_SMALL_DEG} in y^2: max rel approx err {err:.2e}")
    return c


# ---------------------------------------------------------------- ea_weights: small-depth series
#
# With s = (x_f + x_b)/2, delta = (x_b - x_f)/2 the optical depth along the piece is
#   phi(u) = s u - delta u (1 - u),  u in [0, 1],
# so w_f = int_0^1 (1 - e^{-phi}) du = sum_k (-1)^{k+1}/k! int phi^k du, and
#   int phi^k du = sum_m C(k, m) s^{k-m} (-delta)^m int u^k (1-u)^m du
#                = sum_m C(k,m) s^{k-m} (-delta)^m k! m! / (k+m+1)!.
# alpha = w_f + w_b = 1 - e^{-s} = sum_k (-1)^{k+1} s^k / k!.
# The kernel evaluates alpha and D = w_f - w_b = 2 w_f - alpha,
# then w_f = (alpha + D)/2, w_b = (alpha - D)/2: both are >= alpha/3 for small depth, so neither subtraction cancels.

def _series(kmax: int):
    wf: dict = {}
    for k in range(1, kmax + 1):
        sg = Fraction((-1) ** (k + 1), factorial(k))
        for m in range(k + 1):
            key = (k - m, m)  # power of s, power of delta
            wf[key] = wf.get(key, 0) + sg * comb(k, m) * (-1) ** m * Fraction(
                factorial(k) * factorial(m), factorial(k + m + 1))
    alpha = {(k, 0): Fraction((-1) ** (k + 1), factorial(k)) for k in range(1, kmax + 1)}
    D = {key: 2 * wf.get(key, 0) - alpha.get(key, 0) for key in set(wf) | set(alpha)}
    return alpha, D


def ea_series(report: list, s0: float = EA_S_POLY, suffix: str = "", macro: str = "EA_S_POLY",
              double: bool = False) -> str:
    """The series' kernel functions for s <= S0: float32 (terms below EA_SERIES_TOL dropped) or DOUBLE
    (float64 literals and types, EA_SERIES_TOL_DOUBLE)."""
    real, lit, tol = ("double", f64, EA_SERIES_TOL_DOUBLE) if double else ("float", f32, EA_SERIES_TOL)
    alpha, D = _series(16)
    # Term s^j delta^m contributes at most |c| s0^(j+m) (|delta| <= s); weights are >= s/3.
    def keep(c):
        return {k: v for k, v in c.items() if v != 0 and 3 * abs(float(v)) * s0 ** sum(k) > tol * s0}

    ka, kd = keep(alpha), keep(D)
    assert all(m == 0 for _, m in ka) and min(j for j, _ in ka) == 1
    na = max(j for j, _ in ka)
    assert sorted(ka) == [(j, 0) for j in range(1, na + 1)], "alpha series must be contiguous"
    mmax = max(m for _, m in kd)
    polys = []  # P_m(s) coefficients from s^lo, contiguous
    for m in range(mmax + 1):
        js = sorted(j for j, mm in kd if mm == m)
        lo = 2 if m == 0 else 0
        assert js == list(range(lo, js[-1] + 1)), f"D series for delta^{m} must run s^{lo}..: {js}"
        polys.append([float(D[(j, m)]) for j in js])
    n_terms = na + sum(len(p) for p in polys)

    def horner(coefs, x):
        # fused: one rounding per term, and one dependent operation instead of two (the series is
        # the latency chain of most cell steps); fma is correctly rounded on every OpenCL device.
        # Literals are K(c): K empty in the scalar functions, a vector cast in the packet walk
        # (cl/vf_packet.h), so both evaluate the same operations in the same order, bitwise alike.
        expr = f"K({lit(coefs[-1])})"
        for c in coefs[-2::-1]:
            expr = f"fma({x}, {expr}, K({lit(c)}))"
        return expr

    name = suffix.upper()
    # D's Horner in delta, nested: the same operations as a chain of statements
    d_expr = horner(polys[mmax], "s")
    for m in range(mmax - 1, 0, -1):
        d_expr = f"fma(delta, {d_expr}, {horner(polys[m], 's')})"
    d_expr = f"fma(delta, {d_expr}, (s * s) * ({horner(polys[0], 's')}))"
    lines = [
        f"#define {macro} {lit(s0)}   /* s <= this: series; "
        f"terms below {tol:g} of the weight at s = {macro} dropped */",
        f"/* alpha(s) = 1 - e^-s = s + s (s (-1/2 + s/6 - ...)), Taylor, {na} terms, Horner in fma; "
        "the leading s is added in the last fma */",
        f"#define EA_SERIES_ALPHA{name}(s, K) "
        f"fma(s, s * ({horner([float(alpha[(j, 0)]) for j in range(2, na + 1)], 's')}), s)",
        f"VF_INLINE {real} ea_series_alpha{suffix}({real} s) {{ return EA_SERIES_ALPHA{name}(s, ); }}",
        "/* D = w_f - w_b = s^2 P_0(s) + delta (P_1(s) + delta (P_2(s) + ...)), "
        f"exact rational Taylor coefficients; {n_terms - na} terms */",
        f"#define EA_SERIES_D{name}(s, delta, K) {d_expr}",
        f"VF_INLINE {real} ea_series_D{suffix}({real} s, {real} delta) {{ return EA_SERIES_D{name}(s, delta, ); }}",
    ]
    report.append(f"ea series ({real}) s<={s0}: {n_terms} coefficients (alpha {na}, D {[len(p) for p in polys]})")
    return "\n".join(lines)


def ea_gauss(report: list, regimes_in=EA_GAUSS, double: bool = False) -> str:
    """Gauss-Legendre on [0,1] for w_f = int (1-u) tau(u) e^{-phi(u)} du, w_b = int u tau(u) e^{-phi(u)} du
    (positive integrands); DOUBLE: the float64 table (EA_GLD*), else float32 (EA_GL*)."""
    real, lit, pre = ("double", f64, "EA_GLD") if double else ("float", f32, "EA_GL")
    nodes, weights, regimes = [], [], []
    first = 0
    for smax, n in regimes_in:
        x, w = np.polynomial.legendre.leggauss(n)
        u, W = (x + 1) / 2, w / 2
        for ui, Wi in zip(u, W):
            # phi(u) = x_f (u - u^2/2) + x_b u^2/2 ; tau(u) D = x_f (1-u) + x_b u ; all coefficients >= 0
            nodes.append((ui - ui * ui / 2, ui * ui / 2, 1 - ui, ui))
            weights.append((Wi * (1 - ui), Wi * ui))
        regimes.append((smax, first, n))
        first += n
    lines = ["/* node i: (u - u^2/2, u^2/2, 1 - u, u); "
             "weight i: (W (1-u), W u), W the Gauss-Legendre weight on [0,1] */"]
    lines.append(f"__constant {real}4 {pre}_NODE[{len(nodes)}] = {{")
    lines += [f"    ({real}4)(" + ", ".join(lit(v) for v in nd) + ")," for nd in nodes]
    lines.append("};")
    lines.append(f"__constant {real}2 {pre}_WEIGHT[{len(weights)}] = {{")
    lines += [f"    ({real}2)(" + ", ".join(lit(v) for v in wt) + ")," for wt in weights]
    lines.append("};")
    for i, (smax, fst, n) in enumerate(regimes):
        lines.append(f"#define {pre}{i}_S {lit(smax)}   /* s <= this: {n} nodes from {pre}_NODE[{fst}] */")
        lines.append(f"#define {pre}{i}_FIRST {fst}")
        lines.append(f"#define {pre}{i}_N {n}")
    report.append(f"ea gauss regimes ({real}): {regimes}")
    return "\n".join(lines)


def replace_block(text: str, name: str, body: str) -> str:
    pat = re.compile(rf"(/\* BEGIN GENERATED {name} [^\n]*\*/\n).*?(/\* END GENERATED {name} \*/)", re.S)
    if not pat.search(text):
        raise SystemExit(f"gen_special_coeffs: marker 'BEGIN GENERATED {name}' not found")
    return pat.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the headers instead of writing them")
    ap.add_argument("--report", action="store_true", help="print the float64 approximation errors")
    args = ap.parse_args(argv)
    report: list = []
    sp = special_tables(report)
    series = ea_series(report)
    thin = ea_series(report, EA_S_THIN, "_thin", "EA_S_THIN")
    ultra = ea_series(report, EA_S_ULTRA, "_ultra", "EA_S_ULTRA")
    gauss = ea_gauss(report)
    gauss_double = ea_gauss(report, EA_GAUSS_DOUBLE, double=True)
    series_double = {f"ea_series_double{sfx}": ea_series(report, s0, f"_double{sfx}", f"EA_SD{sfx.upper()}",
                                                         double=True)
                     for s0, sfx in EA_SERIES_DOUBLE}
    targets = {CL / "vf_special.h": {"erfcx": sp["erfcx"], "dawson": sp["dawson"]},
               CL / "vf_integrate.h": {"ea_series": series, "ea_series_thin": thin, "ea_series_ultra": ultra,
                                      "ea_gauss": gauss, "ea_gauss_double": gauss_double,
                                      **series_double}}
    stale = []
    for path, blocks in targets.items():
        text = path.read_text()
        new = text
        for name, body in blocks.items():
            new = replace_block(new, name, body)
        if new != text:
            stale.append(path.name)
            if not args.check:
                path.write_text(new)
    if args.report:
        print("\n".join(report))
    if args.check and stale:
        print(f"gen_special_coeffs: stale tables in {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
