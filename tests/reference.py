"""Float64 reference renderer for tetrahedral meshes (emission-absorption, Max 1995), independent of vfray.

It is the exact answer the kernels are checked against: every ray is clipped against every tet, the
segments are sorted, split at every transfer-function breakpoint and each piece is integrated in
closed form (ea_piece). Nothing is approximated except by float64 rounding; there is no early ray
termination. Speed is not a goal: it is meant for small images.

Beyond the plain integral, render_reference(..., features=Features(...), aov=True) and render_rays take one
record: Features(shade=Shade(ambient, diffuse, specular, specular_power, light), iso=(Iso(value, opacity,
color), ...), clip=((nx, ny, nz, D), ...), clip_box=(x0, y0, z0, x1, y1, z1), surfaces=(Surface(vertices,
triangles, color, normals), ...)): gradient-shaded volumes, exact isosurfaces, clip planes (n.p <= D kept) and
opaque surfaces, all exact. With aov=True the result is (rgba, depth, hit): depth the first entry into the
(clipped) mesh, hit the first opaque isosurface or surface, +inf where none. The model (what the kernels
must match) is in tests/reference_features.py; features=None is the plain integral, bit for bit.
"""

import numpy as np
import scipy.special

import reference_features as rf

__all__ = ["camera_rays", "render_reference", "render_rays", "ray_segments", "integrate_segment", "ea_piece",
           "parse_tf", "Features", "Shade", "Iso", "Surface"]
Features, Shade, Iso, Surface = rf.Features, rf.Shade, rf.Iso, rf.Surface  # the option records (module docstring)

# ---------------------------------------------------------------------------------------------------------------
# ea_piece: one piece with tau and c linear in t (Max 1995, sec. 4 with linear tau)
#
# With u in [0, 1] across a piece of length D, a = D tau_f, b = D tau_b, the optical depth to u is
# E(u) = a u + (b - a) u^2 / 2 and T(u) = exp(-E(u)). Integrating C = D int c tau T du by parts
# (D tau T du = -dT) with c linear gives exactly C = c_f (1 - Psi) + c_b (Psi - zeta), where
# Psi = int_0^1 T du and zeta = T(1) = exp(-(a + b) / 2).
# ---------------------------------------------------------------------------------------------------------------

# Up to this optical-depth coefficient the closed form cancels (Psi ~ 1, zeta ~ 1), so w_f = int (1 - T) and
# w_b = int (T - zeta) are integrated directly by 64-point Gauss-Legendre with cancellation-free integrands
# (entire, |E'| <= 5: ~2e-15 relative against mpmath, limited by numpy's node accuracy, not by the rule).
# Above it zeta <= e^-2.5, so the closed form's subtraction costs at most a few per cent of one digit.
_GL_MAX = 5.0
_GL_X, _GL_W = np.polynomial.legendre.leggauss(64)
_GL_U = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
# |b - a| below this (relative) is the equal-tau case; the relative error of that shortcut is ~1e-14 / a.
_EQUAL_REL = 1e-14


def _psi_closed(a, b, zeta):
    """Psi = int_0^1 exp(-a u - (b - a) u^2 / 2) du for max(a, b) > _GL_MAX, by completing the square.

    b > a: Psi = sqrt(pi / k) / 2 * (erfcx(x0) - zeta erfcx(x1)), k = (b - a) / 2;
    b < a: Psi = (F(x0) - zeta F(x1)) / sqrt(k), k = (a - b) / 2, F = Dawson's integral;
    with x0 = a / (2 sqrt k), x1 = b / (2 sqrt k). Here zeta <= e^-2.5 and the second term is the smaller,
    so the subtraction loses at most a few per cent; erfcx and dawsn carry the large-argument asymptotics.
    """
    psi = np.empty_like(a)
    d = b - a
    equal = np.abs(d) <= _EQUAL_REL * (a + b)
    up = (d > 0) & ~equal
    down = (d < 0) & ~equal
    m = 0.5 * (a[equal] + b[equal])
    psi[equal] = -np.expm1(-m) / m
    sk = np.sqrt(0.5 * d[up])
    psi[up] = 0.5 * np.sqrt(np.pi) / sk * (scipy.special.erfcx(0.5 * a[up] / sk)
                                           - zeta[up] * scipy.special.erfcx(0.5 * b[up] / sk))
    sk = np.sqrt(-0.5 * d[down])
    psi[down] = (scipy.special.dawsn(0.5 * a[down] / sk) - zeta[down] * scipy.special.dawsn(0.5 * b[down] / sk)) / sk
    # An infinite extinction anywhere in the piece makes it opaque from its front.
    psi[np.isinf(a) | np.isinf(b)] = 0.0
    return psi


def ea_piece(D, tau_f, tau_b):
    """Weights of one piece of length D with extinction linear from tau_f (front) to tau_b (back).

    Returns (w_f, w_b, zeta): the piece's premultiplied colour is c_f*w_f + c_b*w_b for colour linear from
    c_f to c_b, and zeta = exp(-D (tau_f + tau_b) / 2) is its transmittance (so w_f + w_b = 1 - zeta).
    Broadcasts over array arguments; accurate to ~1e-15 relative for optical depths from 0 to beyond 1e4.
    """
    D, tau_f, tau_b = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (D, tau_f, tau_b)))
    shape = D.shape
    a = (D * tau_f).ravel()
    b = (D * tau_b).ravel()
    if np.isnan(a).any() or np.isnan(b).any() or (a < 0).any() or (b < 0).any():
        raise ValueError("ea_piece: D * tau must be non-negative numbers")
    zeta = np.exp(-0.5 * (a + b))
    w_f = np.empty_like(a)
    w_b = np.empty_like(a)

    near = np.maximum(a, b) <= _GL_MAX
    an, bn, u = a[near, None], b[near, None], _GL_U
    # E(u) and E(1) - E(u) written as sums of non-negative terms, so neither cancels.
    E = 0.5 * u * (an * (2.0 - u) + bn * u)
    E_rest = 0.5 * (1.0 - u) * (an * (1.0 - u) + bn * (1.0 + u))
    w_f[near] = -np.expm1(-E) @ _GL_W
    w_b[near] = (np.exp(-E) * -np.expm1(-E_rest)) @ _GL_W

    far = ~near
    psi = _psi_closed(a[far], b[far], zeta[far])
    w_f[far] = 1.0 - psi
    w_b[far] = psi - zeta[far]
    return w_f.reshape(shape), w_b.reshape(shape), zeta.reshape(shape)


# ---------------------------------------------------------------------------------------------------------------
# Transfer function
# ---------------------------------------------------------------------------------------------------------------

class _TF:
    """A parsed transfer function: colour and extinction control points and the union of breakpoints."""

    def __init__(self, tf):
        color = np.atleast_2d(np.asarray(tf["color"], dtype=np.float64))
        ext = np.atleast_2d(np.asarray(tf["extinction"], dtype=np.float64))
        if color.shape[1] != 4 or ext.shape[1] != 2 or len(color) == 0 or len(ext) == 0:
            raise ValueError("tf: 'color' rows are [s, r, g, b] and 'extinction' rows are [s, tau], at least one each")
        for name, xs in (("color", color[:, 0]), ("extinction", ext[:, 0])):
            if np.any(np.diff(xs) < 0) or not np.all(np.isfinite(xs)):
                raise ValueError(f"tf: '{name}' control points must be finite and sorted by s")
        if np.any(ext[:, 1] < 0):
            raise ValueError("tf: extinction must be non-negative")
        self.color_s, self.color_v = color[:, 0], color[:, 1:]
        self.ext_s, self.ext_v = ext[:, 0], ext[:, 1]
        self.breaks = np.unique(np.concatenate([self.color_s, self.ext_s]))

    def tau(self, s):
        """Extinction at s (np.interp clamps to the end values; a single point is a constant)."""
        return np.interp(s, self.ext_s, self.ext_v)

    def color(self, s):
        """Colour (..., 3) at s."""
        return np.stack([np.interp(s, self.color_s, self.color_v[:, k]) for k in range(3)], axis=-1)


def parse_tf(tf):
    """Validate a transfer-function dict {"color": [[s, r, g, b], ...], "extinction": [[s, tau], ...]}."""
    return tf if isinstance(tf, _TF) else _TF(tf)


def _tf_piece(xs, vs, s_front, s_back):
    """Values of a piecewise-linear function at both ends of pieces that lie inside one control interval.

    The interval is the one containing the piece's midpoint, so a repeated control point (a step) gives each
    side its own one-sided limit; beyond the end points the function is clamped.
    """
    n = len(xs)
    if n == 1:
        v = np.broadcast_to(vs[0], s_front.shape + vs.shape[1:])
        return v, v
    j = np.searchsorted(xs, 0.5 * (s_front + s_back), side="right")
    left = np.clip(j - 1, 0, n - 2)
    x0, x1 = xs[left], xs[left + 1]
    width = np.where(x1 > x0, x1 - x0, 1.0)
    out = []
    for s in (s_front, s_back):
        w = np.clip((s - x0) / width, 0.0, 1.0)
        w = np.where(j == 0, 0.0, np.where(j == n, 1.0, w))
        if vs.ndim == 2:
            w = w[..., None]
        out.append(vs[left] + w * (vs[left + 1] - vs[left]))
    return out[0], out[1]


def _split_pieces(t0, t1, s0, s1, breaks):
    """Split segments (arrays, in ray order) at every breakpoint strictly inside their scalar range.

    Returns per piece, in ray order: length D, scalar at its front and back, and the segment it belongs to.
    The breakpoints' own s values are used at the splits, so the TF is evaluated exactly there.
    """
    ns = len(t0)
    lo, hi = np.minimum(s0, s1), np.maximum(s0, s1)
    i_lo = np.searchsorted(breaks, lo, side="right")
    i_hi = np.searchsorted(breaks, hi, side="left")
    n_in = np.maximum(i_hi - i_lo, 0)
    n_nodes = n_in + 2
    seg = np.repeat(np.arange(ns), n_nodes)
    start = np.cumsum(n_nodes) - n_nodes
    pos = np.arange(n_nodes.sum()) - start[seg]
    interior = (pos >= 1) & (pos <= n_in[seg])
    # Interior nodes walk the breakpoints upwards when s grows along the ray, downwards otherwise.
    idx = np.where(s1[seg] >= s0[seg], i_lo[seg] + pos - 1, i_hi[seg] - pos)
    s_node = np.where(pos == 0, s0[seg], s1[seg])
    s_node[interior] = breaks[idx[interior]]
    lam = np.where(pos == 0, 0.0, 1.0)
    si = seg[interior]
    lam[interior] = (s_node[interior] - s0[si]) / (s1[si] - s0[si])
    front = np.ones(len(seg), dtype=bool)
    front[start + n_nodes - 1] = False
    f = np.nonzero(front)[0]
    D = (lam[f + 1] - lam[f]) * (t1 - t0)[seg[f]]
    return D, s_node[f], s_node[f + 1], seg[f]


def _integrate_pieces(t0, t1, s0, s1, tf):
    """Premultiplied colour (P, 3) and optical depth (P,) of every piece of the segments, in ray order."""
    rgb, depth, _, _ = _integrate_pieces_of(t0, t1, s0, s1, tf)
    return rgb, depth


def _integrate_pieces_of(t0, t1, s0, s1, tf):
    """_integrate_pieces, and per piece its segment and w_f + w_b (the weight of a constant colour, 1 - zeta)."""
    D, sf, sb, seg = _split_pieces(t0, t1, s0, s1, tf.breaks)
    tau_f, tau_b = _tf_piece(tf.ext_s, tf.ext_v, sf, sb)
    c_f, c_b = _tf_piece(tf.color_s, tf.color_v, sf, sb)
    w_f, w_b, _ = ea_piece(D, tau_f, tau_b)
    rgb = c_f * w_f[:, None] + c_b * w_b[:, None]
    return rgb, 0.5 * D * (tau_f + tau_b), seg, w_f + w_b


def _composite(rgb, depth):
    """Front-to-back over of pieces in ray order: C = sum T_before * C_piece, alpha = 1 - exp(-sum depth)."""
    before = np.concatenate([[0.0], np.cumsum(depth)[:-1]])
    color = (np.exp(-before)[:, None] * rgb).sum(axis=0)
    return color, depth.sum()


def integrate_segment(t0, t1, s0, s1, tf):
    """Exact EA integral over one straight segment [t0, t1] with s linear from s0 to s1.

    The segment is split at every TF breakpoint it crosses and each piece is integrated with ea_piece.
    Returns (rgb (3,), optical_depth): premultiplied colour as seen from the segment's front, and the
    optical depth (its alpha is 1 - exp(-optical_depth)).
    """
    if not t1 >= t0:
        raise ValueError("integrate_segment: need t1 >= t0")
    arr = [np.array([x], dtype=np.float64) for x in (t0, t1, s0, s1)]
    return _composite(*_integrate_pieces(*arr, parse_tf(tf)))


# ---------------------------------------------------------------------------------------------------------------
# Camera (gluLookAt)
# ---------------------------------------------------------------------------------------------------------------

def camera_rays(eye, center, up, width, height, *, ortho_half_height=None, fov_deg=None):
    """Pixel-centre rays of a gluLookAt camera: (origins (H, W, 3), unit dirs (H, W, 3), tmin).

    f = normalize(center - eye), r = normalize(f x up), u = r x f; pixel [j, i] sits at
    x = 2(i + 0.5)/W - 1, y = 1 - 2(j + 0.5)/H (row 0 on top). Orthographic: origin
    eye + x*Hh*(W/H)*r + y*Hh*u, direction f, tmin = -inf (the whole line). Perspective:
    origin eye, direction normalize(f + x*tan(fov/2)*(W/H)*r + y*tan(fov/2)*u), tmin = 0.
    """
    if (ortho_half_height is None) == (fov_deg is None):
        raise ValueError("camera_rays: give exactly one of ortho_half_height and fov_deg")
    eye, center, up = (np.asarray(v, dtype=np.float64) for v in (eye, center, up))
    f = center - eye
    f = f / np.linalg.norm(f)
    r = np.cross(f, up)
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    x = 2.0 * (np.arange(width) + 0.5) / width - 1.0
    y = 1.0 - 2.0 * (np.arange(height) + 0.5) / height
    X, Y = np.meshgrid(x, y)  # (H, W): X[j, i] = x[i], Y[j, i] = y[j]
    X, Y = X[..., None], Y[..., None]
    aspect = width / height
    if ortho_half_height is not None:
        hh = float(ortho_half_height)
        origins = eye + X * (hh * aspect) * r + Y * hh * u
        dirs = np.broadcast_to(f, origins.shape).copy()
        return origins, dirs, -np.inf
    th = np.tan(np.radians(float(fov_deg)) / 2.0)
    dirs = f + X * (th * aspect) * r + Y * th * u
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    origins = np.broadcast_to(eye, dirs.shape).copy()
    return origins, dirs, 0.0


# ---------------------------------------------------------------------------------------------------------------
# Ray / mesh
# ---------------------------------------------------------------------------------------------------------------

# Face k of a tet is the one opposite vertex k.
_FACES = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
# A tet is degenerate (skipped) when |6V| <= this times its longest edge cubed.
_FLAT_REL = 1e-12
# Segments overlapping the ones before them by more than this (relative to the scene) are duplicates.
_DUP_REL = 1e-12


class _Mesh:
    """Per-mesh precomputation: canonical face planes, inside signs and the scalar gradient of every tet."""

    def __init__(self, points, tets, scalar):
        points = np.asarray(points, dtype=np.float64)
        tets = np.asarray(tets, dtype=np.int64)
        scalar = np.asarray(scalar, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or tets.ndim != 2 or tets.shape[1] != 4:
            raise ValueError("mesh: points must be (n, 3) and tets (m, 4)")
        cell = scalar.shape == (len(tets),) and len(tets) != len(points)
        if scalar.shape != (len(points),) and not cell:
            raise ValueError("mesh: scalar must have one value per point (or, for cell data, per tet)")
        p = points[tets]
        edges = p[:, 1:] - p[:, :1]
        all_edges = p[:, [1, 2, 3, 2, 3, 3]] - p[:, [0, 0, 0, 1, 1, 2]]
        longest = np.sqrt((all_edges ** 2).sum(-1).max(-1))
        ok = np.abs(np.linalg.det(edges)) > _FLAT_REL * longest ** 3
        tets, p, edges = tets[ok], p[ok], edges[ok]
        if cell:
            scalar = scalar[ok]
        self.n_skipped = int((~ok).sum())
        self.cell = cell

        # Each face plane is built once from its vertices in sorted global order, so the two tets sharing a
        # face get bit-identical crossing parameters (no gap, no overlap at shared faces).
        tri = np.sort(tets[:, _FACES], axis=-1)  # (m, 4, 3)
        faces, self.face_of = _unique_triples(tri.reshape(-1, 3))
        self.face_of = self.face_of.reshape(-1, 4)
        fa, fb, fc = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
        self.normal = np.cross(fb - fa, fc - fa)
        self.offset = _dot3(self.normal, fa)
        # sign of the opposite vertex: inside the tet is sign * (n.x - h) >= 0
        n_t = self.normal[self.face_of]
        self.sign = np.sign(_dot3(n_t, p) - self.offset[self.face_of])

        # s(x) = s0 + g.(x - v0); g solves edges @ g = s_k - s0 (barycentric interpolation, linear in x).
        if cell:  # cell data: the scalar is constant over each tet
            self.grad, self.s_base = np.zeros((len(tets), 3)), scalar.copy()
        else:
            sv = scalar[tets]
            self.grad = np.linalg.solve(edges, (sv[:, 1:] - sv[:, :1])[..., None])[..., 0]
            self.s_base = sv[:, 0] - _dot3(self.grad, p[:, 0])
        # Unit gradients: the normals of the shading and the isosurfaces (zero where the gradient is).
        g_len = np.sqrt(_dot3(self.grad, self.grad))[:, None]
        self.unit_grad = np.where(g_len > 0, self.grad / np.where(g_len > 0, g_len, 1.0), 0.0)
        # Bounding spheres, slightly enlarged so that rounding can never cull a tet the ray touches.
        self.centroid = p.mean(axis=1)
        self.radius2 = (np.sqrt(((p - self.centroid[:, None]) ** 2).sum(-1).max(-1)) * (1 + 1e-9) + 1e-300) ** 2
        self.center = 0.5 * (points.min(0) + points.max(0))
        self.diag = float(np.linalg.norm(points.max(0) - points.min(0))) if len(points) else 0.0


def _unique_triples(tri):
    """np.unique(tri, axis=0, return_inverse=True) of sorted id triples, as one int64 key each (the same
    lexicographic order, ~20x faster: LOX Post's 2 M face triples in 0.3 s instead of 6 s)."""
    n = int(tri.max()) + 1 if tri.size else 1
    if n > 2**21:  # the key would overflow int64
        return np.unique(tri, axis=0, return_inverse=True)
    key = (tri[:, 0] * n + tri[:, 1]) * n + tri[:, 2]
    uk, inverse = np.unique(key, return_inverse=True)
    return np.stack([uk // (n * n), (uk // n) % n, uk % n], axis=1), inverse


def _dot3(a, b):
    """Row-wise 3-vector dot product written out, so equal inputs give bit-equal outputs wherever they sit."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _segments(mesh, o, d, tmin):
    """Clip one ray against every tet; returns sorted, deduplicated (t_in, t_out, s_in, s_out)."""
    _, t_in, t_out, s_o, s_d = _segment_lines(mesh, o, d, tmin)
    return t_in, t_out, s_o + t_in * s_d, s_o + t_out * s_d


def _ray_tol(mesh, o):
    """Segments of one ray closer than this in t meet (or duplicate each other)."""
    return _DUP_REL * (mesh.diag + np.linalg.norm(o - mesh.center) + 1.0)


def _segment_lines(mesh, o, d, tmin):
    """_segments as (tets, t_in, t_out, s_o, s_d): each segment's tet and its scalar s_o + t s_d along the ray."""
    # Only tets whose bounding sphere the line meets can be hit: a conservative cull, so nothing is lost.
    off_axis = np.cross(mesh.centroid - o, d)  # |off_axis| / |d| is the centroid's distance from the line
    cand = np.nonzero(_dot3(off_axis, off_axis) <= mesh.radius2 * _dot3(d, d))[0]
    face = mesh.face_of[cand]
    normal, sign = mesh.normal[face], mesh.sign[cand]
    num = mesh.offset[face] - _dot3(normal, o)  # plane: n.(o + t d) = h  ->  t = num / den
    den = _dot3(normal, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_face = num / den
    sd = sign * den
    t_in = np.where(sd > 0, t_face, -np.inf).max(axis=1)
    t_out = np.where(sd < 0, t_face, np.inf).min(axis=1)
    # A ray parallel to a face is outside when its origin is on the wrong side; in the plane counts as inside.
    outside = ((sd == 0) & (sign * num > 0)).any(axis=1)
    t_in = np.maximum(t_in, tmin)
    sel = np.nonzero((t_out > t_in) & ~outside)[0]
    hit, t_in, t_out = cand[sel], t_in[sel], t_out[sel]
    order = np.lexsort((t_out, t_in))
    hit, t_in, t_out = hit[order], t_in[order], t_out[order]

    # A ray running exactly inside a shared face (or along a shared edge) gets the same segment from every
    # tet touching it. Keep a segment only if it starts at or after the end of everything before it.
    tol = _ray_tol(mesh, o)
    covered = np.maximum.accumulate(np.concatenate([[-np.inf], t_out]))[:-1]
    keep = t_in >= covered - tol
    if np.any(~keep & (t_out > covered + tol)):
        raise ValueError("ray_segments: tets overlap along a ray (the mesh is not a valid tetrahedralisation)")
    hit, t_in, t_out = hit[keep], t_in[keep], t_out[keep]

    s_o = mesh.s_base[hit] + _dot3(mesh.grad[hit], o)
    s_d = _dot3(mesh.grad[hit], d)
    return hit, t_in, t_out, s_o, s_d


def ray_segments(points, tets, scalar, origin, direction, tmin=-np.inf):
    """The ray's segments through the mesh, sorted and deduplicated: (t_in, t_out, s_in, s_out) arrays.

    t is in units of |direction| along origin + t * direction; only t >= tmin is kept.
    """
    return _segments(_Mesh(points, tets, scalar), np.asarray(origin, dtype=np.float64),
                     np.asarray(direction, dtype=np.float64), tmin)


# The last mesh's precomputation, reused while the same arrays come back (a test's several views of a big
# mesh: LOX Post's face table alone takes seconds); keyed by the arrays' identity and kept with them.
_LAST: list = []


def _prepared(points, tets, scalar) -> _Mesh:
    key = (id(points), id(tets), id(scalar))
    if _LAST and _LAST[0][0] == key and all(a is b for a, b in zip(_LAST[0][1], (points, tets, scalar))):
        return _LAST[0][2]
    mesh = _Mesh(points, tets, scalar)
    _LAST[:] = [(key, (points, tets, scalar), mesh)]
    return mesh


def render_rays(points, tets, scalar, tf, origins, dirs, tmin, features=None, *, aov=False):
    """Premultiplied RGBA (..., 4) float64 of arbitrary rays; origins and dirs broadcast, (..., 3) each.

    dirs are normalised here, so t (and tmin, 0 or -inf in practice) is world distance along each ray. FEATURES
    (a Features record, see the module docstring) adds shading, isosurfaces, clip planes and surfaces; None is
    the plain integral. With AOV the result is (rgba, depth, hit), depth and hit (...,) as the module says.
    """
    mesh = _prepared(points, tets, scalar)
    tf = parse_tf(tf)
    if features is not None and not isinstance(features, Features):
        raise ValueError("render_rays: features is a Features record (or None)")
    if features is not None and features.iso and mesh.cell:
        raise ValueError("iso: needs point data (a cell field is constant in each tet and crosses no value there)")
    origins, dirs = np.broadcast_arrays(np.asarray(origins, dtype=np.float64), np.asarray(dirs, dtype=np.float64))
    shape = origins.shape[:-1]
    o_flat = origins.reshape(-1, 3)
    d_flat = dirs.reshape(-1, 3) / np.linalg.norm(dirs.reshape(-1, 3), axis=1, keepdims=True)
    out = np.zeros((len(o_flat), 4))
    depth_aov = np.full(len(o_flat), np.inf)
    hit_aov = np.full(len(o_flat), np.inf)
    for k in range(len(o_flat)):  # one ray at a time, vectorised over the tets and the pieces
        if features is not None:
            out[k], depth_aov[k], hit_aov[k] = _trace(mesh, tf, features, o_flat[k], d_flat[k], tmin)
            continue
        t_in, t_out, s_in, s_out = _segments(mesh, o_flat[k], d_flat[k], tmin)
        if len(t_in) == 0:
            continue
        color, depth = _composite(*_integrate_pieces(t_in, t_out, s_in, s_out, tf))
        out[k, :3] = color
        out[k, 3] = -np.expm1(-depth)
        depth_aov[k] = t_in[0]
    rgba = out.reshape(shape + (4,))
    return (rgba, depth_aov.reshape(shape), hit_aov.reshape(shape)) if aov else rgba


def render_reference(points, tets, scalar, tf, *, eye, center, up, width, height, ortho_half_height=None,
                     fov_deg=None, features=None, aov=False):
    """The exact image: (height, width, 4) float64 premultiplied RGBA, row 0 = top (see camera_rays); FEATURES
    and AOV as in render_rays."""
    origins, dirs, tmin = camera_rays(eye, center, up, width, height, ortho_half_height=ortho_half_height,
                                      fov_deg=fov_deg)
    return render_rays(points, tets, scalar, tf, origins, dirs, tmin, features, aov=aov)


# ---------------------------------------------------------------------------------------------------------------
# Shading, isosurfaces, clip planes and surfaces on one ray (the model and the geometry: reference_features.py)
# ---------------------------------------------------------------------------------------------------------------

def _trace(mesh, tf, feat, o, d, tmin):
    """(rgba (4,), depth, hit) of one ray with FEAT: the volume cut to the clip interval and split at every
    layer (isosurface crossing, surface hit), shaded per tet, composited front to back with the layers and
    stopped at the first opaque one."""
    tet, t_in, t_out, s_o, s_d = _segment_lines(mesh, o, d, tmin)
    s_in, s_out = s_o + t_in * s_d, s_o + t_out * s_d
    normals, offsets = feat.planes()
    t_lo, t_hi = rf.clip_interval(normals, offsets, o, d) if len(offsets) else (-np.inf, np.inf)
    # Crossings are found on the whole chain (the tie rule needs the carried nodes), then clipped like the volume.
    contiguous = np.zeros(len(t_in), dtype=bool)
    contiguous[1:] = t_in[1:] - t_out[:-1] <= _ray_tol(mesh, o)
    lt, lrgb, lop = rf.iso_layers(feat.iso, feat.shade, tf.color, mesh.unit_grad[tet], d, t_in, t_out, s_in, s_out,
                                  contiguous)
    keep = (lt >= t_lo) & (lt <= t_hi)
    surface = rf.first_surface_hit(feat.surfaces, feat.shade, o, d, lambda t: (t > tmin) & (t >= t_lo) & (t <= t_hi))
    lt, lrgb, lop = (np.concatenate([x[keep], y]) for x, y in zip((lt, lrgb, lop), surface))

    # The volume: each segment cut to [t_lo, t_hi] (s is linear along it, so the cut is exact), then split at
    # the layers strictly inside it.
    a, b = np.maximum(t_in, t_lo), np.minimum(t_out, t_hi)
    sel = np.nonzero(b > a)[0]
    tet, a, b, s_o, s_d = tet[sel], a[sel], b[sel], s_o[sel], s_d[sel]
    sub, t0, t1 = rf.split_at(a, b, lt)
    rgb, depth, piece, weight = _integrate_pieces_of(t0, t1, s_o[sub] + t0 * s_d[sub], s_o[sub] + t1 * s_d[sub], tf)
    if feat.shade is not None:
        # The tet's gradient is constant, so the lit colour factor * c + specular stays linear in s: the exact
        # weights of the unlit colour carry over, and the constant specular takes w_f + w_b.
        factor, specular = rf.lighting(feat.shade, mesh.unit_grad[tet[sub[piece]]], d)
        rgb = factor[:, None] * rgb + (specular * weight)[:, None]
    rgb, depth, hit = rf.layered(t0[piece], rgb, depth, lt, lrgb, lop)
    out = np.zeros(4)
    if len(depth):
        color, total = _composite(rgb, depth)
        out[:3], out[3] = color, -np.expm1(-total)
    return out, (a[0] if len(a) else np.inf), hit
