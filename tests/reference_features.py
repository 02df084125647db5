"""Shading, isosurfaces, clip planes and surfaces of the float64 reference (tests/reference.py): the option records
and the per-ray geometry, plain array functions that reference.py integrates. The model, which the kernels match:

Shading (Features.shade = Shade(), off when None). vtkVolumeProperty's model and defaults: ambient 0.1, diffuse 0.7,
specular 0.2, specular power 10, as VTK 9's GPU ray caster applies them (vtkVolumeShaderComposer.h, the lighting of
computeLighting for a headlight): c' = ambient c + diffuse |n.l| c + specular |n.h|^power, the specular white (the
light's colour, not the sample's), no clamp (with the defaults and c in [0, 1], c' <= 1 anyway), alpha untouched. n
is the tet's unit gradient, constant per tet, so c' is linear in s wherever c is and the integral stays exact
(reference.py: factor times the unlit weights, the specular times w_f + w_b). |.| is VTK's two-sided lighting, on by
default (vtkRenderer's TwoSidedLighting = 1; the shader flips n.l and n.h when negative): a gradient's sign is
arbitrary, so both sides of a layer look alike. l points to the light: -Shade.light (light is the direction the
light travels, like a vtkLight's focal point minus its position) or, for the headlight (light=None), -d along each
ray. VTK's volume shader puts the headlight at the eye (l = normalize(eye - p)): for a perspective camera that is
each ray's -d, as here; for an orthographic one this takes the view direction instead, the direction today's surface
light uses (cl/vf_surface.cl), so volume and surfaces share one headlight. v = -d, h = normalize(l + v); no specular
where l + v = 0. A zero gradient (constant vertex values, every cell-data tet) is unshaded: c' = c (VTK's shader
would leave it the ambient term only; the shading issue asks for the plain emission). Cell data is therefore never
shaded here: a kernel that shades it with a cell-to-point gradient needs that field as point data in the reference.

Isosurfaces (Features.iso = (Iso(value, opacity=1, color=None), ...)). Along the ray the scalar is piecewise linear;
a node is above when s >= value (vtkTetra::Contour's case test), a segment crosses when its two nodes differ, at the
exact linear crossing. The node on a face shared by consecutive segments is evaluated once (the front tet's exit
value, carried into the next tet), so an isovalue exactly at vertex values is crossed once, never twice or not at
all; with ">=", value = the field's minimum is never crossed and its maximum is, as in VTK, where the values are
exact (at the mesh's boundary they are interpolated: there such a flat isosurface is grazed, hit or missed as the
rounding falls). Each crossing is a layer of opacity O and colour Iso.color or the TF's colour at value, lit with
the tet's gradient as normal (Shade's model under shading, else today's surface light: 0.25 + 0.75 |n.d|),
premultiplied O c'. Layers are composited in depth order with the volume (optical depth -log(1 - O)); the first
opaque one ends the ray (nothing behind it is integrated) and its depth is the hit AOV. Cell data has no isosurfaces
(ValueError: a constant tet crosses nothing).

Clip planes (Features.clip = ((nx, ny, nz, D), ...), keeping n.p <= D, ParaView's default side; clip_box = (x0,
y0, z0, x1, y1, z1), keeping the inside). The ray's interval is cut exactly, t = (D - n.o) / (n.d) per plane,
and the volume, isosurface crossings and surface hits outside it are dropped; the depth AOV is the first entry
into the clipped mesh. Crossings are found on the unclipped chain, so a clip never creates or moves one.

Surfaces (Features.surfaces = (Surface(vertices, triangles, color, normals=None), ...)): opaque, either side,
first hit after tmin in the clip interval (equal depths: the lowest triangle), lit like an isosurface: without
shading today's light with the triangle's own normal (bit for bit today's walls and --surface), under shading
Shade's model with the blend of its vertex normals where it has them; the volume is integrated up to the hit,
which is the hit AOV when nearer than every opaque isosurface.
"""

import dataclasses

import numpy as np

__all__ = ["Shade", "Iso", "Surface", "Features", "lighting", "clip_interval", "iso_crossings", "surface_hits",
           "iso_layers", "first_surface_hit", "layered", "split_at"]

# Today's surface light (cl/vf_surface.cl, surface_shade): a headlight, ambient 0.25 + diffuse 0.75 |n.d|.
SURFACE_AMBIENT, SURFACE_DIFFUSE = 0.25, 0.75


def _vector(v, name, n=3):
    v = tuple(float(x) for x in np.asarray(v, dtype=np.float64).ravel())
    if len(v) != n or not all(np.isfinite(v)):
        raise ValueError(f"{name}: {n} finite numbers")
    return v


@dataclasses.dataclass(frozen=True)
class Shade:
    """vtkVolumeProperty's lighting coefficients and defaults; LIGHT is the direction the light travels (world),
    None for a headlight (each ray's own direction)."""

    ambient: float = 0.1
    diffuse: float = 0.7
    specular: float = 0.2
    specular_power: float = 10.0
    light: tuple = None

    def __post_init__(self):
        for name in ("ambient", "diffuse", "specular", "specular_power"):
            x = float(getattr(self, name))
            if not (np.isfinite(x) and x >= 0.0):
                raise ValueError(f"shade: {name} must be a finite number >= 0")
            object.__setattr__(self, name, x)
        if self.light is not None:
            light = _vector(self.light, "shade: light")
            if not any(light):
                raise ValueError("shade: light must not be the zero vector")
            object.__setattr__(self, "light", light)


@dataclasses.dataclass(frozen=True)
class Iso:
    """One isosurface: the field's crossing of VALUE, with OPACITY in (0, 1] and COLOR (None: the TF's at VALUE)."""

    value: float
    opacity: float = 1.0
    color: tuple = None

    def __post_init__(self):
        value, opacity = float(self.value), float(self.opacity)
        if not np.isfinite(value):
            raise ValueError("iso: value must be finite")
        if not 0.0 < opacity <= 1.0:
            raise ValueError("iso: opacity must be in (0, 1]")
        object.__setattr__(self, "value", value)
        object.__setattr__(self, "opacity", opacity)
        if self.color is not None:
            object.__setattr__(self, "color", _vector(self.color, "iso: color"))


@dataclasses.dataclass(frozen=True, eq=False)
class Surface:
    """Opaque triangles (float64 (n, 3) vertices, (f, 3) indices) of one COLOR; NORMALS (n, 3) per vertex are
    interpolated across each triangle (smooth shading), None for each triangle's flat normal."""

    vertices: np.ndarray
    triangles: np.ndarray
    color: tuple = (0.85, 0.85, 0.82)
    normals: np.ndarray = None

    def __post_init__(self):
        v = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        t = np.asarray(self.triangles, dtype=np.int64).reshape(-1, 3)
        if len(t) and (t.min() < 0 or t.max() >= len(v)):
            raise ValueError("surface: triangle indices out of range")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "triangles", t)
        object.__setattr__(self, "color", _vector(self.color, "surface: color"))
        if self.normals is not None:
            n = np.asarray(self.normals, dtype=np.float64).reshape(-1, 3)
            if n.shape != v.shape:
                raise ValueError("surface: one normal per vertex")
            object.__setattr__(self, "normals", n)


@dataclasses.dataclass(frozen=True, eq=False)
class Features:
    """Everything the reference adds to the plain integral, as one record: SHADE (None: unshaded volume, today's
    surface light), ISO (Iso records), CLIP ((nx, ny, nz, D) planes keeping n.p <= D), CLIP_BOX ((x0, y0, z0, x1,
    y1, z1), keeping the inside) and SURFACES (Surface records)."""

    shade: Shade = None
    iso: tuple = ()
    clip: tuple = ()
    clip_box: tuple = None
    surfaces: tuple = ()

    def __post_init__(self):
        if self.shade is not None and not isinstance(self.shade, Shade):
            raise ValueError("features: shade is a Shade record (or None)")
        iso = tuple(self.iso)
        surfaces = tuple(self.surfaces)
        if not all(isinstance(i, Iso) for i in iso) or not all(isinstance(s, Surface) for s in surfaces):
            raise ValueError("features: iso holds Iso records and surfaces Surface records")
        clip = tuple(_vector(c, "clip: a plane", 4) for c in self.clip)
        if any(not any(c[:3]) for c in clip):
            raise ValueError("clip: a plane's normal must not be the zero vector")
        box = self.clip_box
        if box is not None:
            box = _vector(box, "clip_box", 6)
            if any(box[k] > box[k + 3] for k in range(3)):
                raise ValueError("clip_box: need x0 <= x1, y0 <= y1, z0 <= z1")
        for name, value in (("iso", iso), ("clip", clip), ("clip_box", box), ("surfaces", surfaces)):
            object.__setattr__(self, name, value)

    def moved(self, offset):
        """The same features in coordinates p - OFFSET (a scene rendered in a shifted frame, as the kernels'
        centred one): the planes' D less n.offset, the box and the surfaces' vertices less offset."""
        offset = np.asarray(_vector(offset, "moved: offset"))
        clip = tuple((*c[:3], c[3] - float(np.dot(c[:3], offset))) for c in self.clip)
        box = None if self.clip_box is None else tuple(np.subtract(self.clip_box, np.tile(offset, 2)))
        surfaces = tuple(Surface(s.vertices - offset, s.triangles, s.color, s.normals) for s in self.surfaces)
        return Features(self.shade, self.iso, clip, box, surfaces)

    def planes(self):
        """(normals (k, 3), offsets (k,)) of every clip half-space n.p <= D, the box's six faces included."""
        rows = list(self.clip)
        if self.clip_box is not None:
            lo, hi = self.clip_box[:3], self.clip_box[3:]
            for k in range(3):
                e = np.eye(3)[k]
                rows += [(*(-e), -lo[k]), (*e, hi[k])]
        rows = np.array(rows, dtype=np.float64).reshape(-1, 4)
        return rows[:, :3], rows[:, 3]


def _dot(a, b):
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def lighting(shade, normals, d):
    """(factor, specular) per row of NORMALS (unit, or zero) for a ray of unit direction D: the lit colour of a
    colour c is factor * c + specular (white light).

    SHADE None is today's surface light: factor 0.25 + 0.75 |n.d|, no specular. Otherwise vtkVolumeProperty's
    model with VTK's two-sided lighting (vtkRenderer's default): l points to the light (-light, or -d for the
    headlight), v = -d to the eye, h = normalize(l + v); factor = ambient + diffuse |n.l|, specular =
    specular * |n.h|^power. A zero normal (zero gradient) is unlit: factor 1, specular 0. When l + v = 0 (the
    light travels straight at the eye) h is undefined and there is no specular.
    """
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(d, dtype=np.float64)
    if shade is None:
        return SURFACE_AMBIENT + SURFACE_DIFFUSE * np.abs(_dot(n, d)), np.zeros(len(n))
    to_light = -d if shade.light is None else -np.asarray(shade.light) / np.linalg.norm(shade.light)
    h = to_light - d
    h_len = np.linalg.norm(h)
    factor = shade.ambient + shade.diffuse * np.abs(_dot(n, to_light))
    if h_len > 0.0:
        specular = shade.specular * np.abs(_dot(n, h / h_len)) ** shade.specular_power
    else:
        specular = np.zeros(len(n))
    unlit = ~n.any(axis=1)
    return np.where(unlit, 1.0, factor), np.where(unlit, 0.0, specular)


def clip_interval(normals, offsets, o, d):
    """(t_lo, t_hi): the part of the line o + t d inside every half-space n.p <= D (an empty one has t_lo > t_hi).

    Each plane cuts at t = (D - n.o) / (n.d) exactly; a plane parallel to the ray keeps all (n.o <= D) or nothing.
    """
    num = offsets - _dot(normals, o)
    den = _dot(normals, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    t_lo = np.max(np.where(den < 0, t, -np.inf), initial=-np.inf)
    t_hi = np.min(np.where(den > 0, t, np.inf), initial=np.inf)
    if np.any((den == 0) & (num < 0)):
        return np.inf, -np.inf
    return t_lo, t_hi


def iso_crossings(t_in, t_out, s_in, s_out, contiguous, value):
    """t of each segment's crossing of VALUE along the ray (NaN where none), segments in ray order.

    A node of the ray's piecewise-linear scalar is 'above' when s >= VALUE (vtkTetra::Contour's case test), and a
    segment holds a crossing when its two nodes differ. The node shared by contiguous segments (CONTIGUOUS[j]:
    segment j starts where j - 1 ends) is evaluated once, by the segment in front, and carried: so a value
    exactly at vertex values is crossed once, never twice or not at all, on either side of a shared face. The
    crossing is the exact point of the linear interpolation between the two nodes.
    """
    a = s_in.copy()
    a[1:] = np.where(contiguous[1:], s_out[:-1], s_in[1:])
    cross = (a >= value) != (s_out >= value)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.clip((value - a) / (s_out - a), 0.0, 1.0)
    return np.where(cross, t_in + lam * (t_out - t_in), np.nan)


def surface_hits(surface, o, d, smooth=True):
    """(t, normal) of every crossing of the line o + t d with SURFACE's triangles (t unrestricted, any side).

    Möller-Trumbore in float64; the normal is the triangle's (unit), or with SMOOTH the barycentric blend of the
    vertex normals (renormalised) when the surface has them. Rays in a triangle's plane do not hit it.
    """
    p = surface.vertices[surface.triangles]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    q = np.cross(d, e2)
    det = _dot(e1, q)
    ok = det != 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        w = o - p[:, 0]
        u = _dot(w, q) * inv
        r = np.cross(w, e1)
        v = _dot(d[None], r) * inv
        t = _dot(e2, r) * inv
    ok &= (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0)
    k = np.nonzero(ok)[0]
    if surface.normals is None or not smooth:
        n = np.cross(e1[k], e2[k])
    else:
        nv = surface.normals[surface.triangles[k]]
        n = (1.0 - u[k] - v[k])[:, None] * nv[:, 0] + u[k][:, None] * nv[:, 1] + v[k][:, None] * nv[:, 2]
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0.0, n / np.where(length > 0.0, length, 1.0), 0.0)
    return t[k], n


def iso_layers(isos, shade, tf_color, normals, d, t_in, t_out, s_in, s_out, contiguous):
    """(t, premultiplied rgb, opacity) of every crossing of ISOS (Iso records) on the ray's chain of segments, lit
    with NORMALS (one per segment: its tet's unit gradient); TF_COLOR(s) gives the colour of an Iso without one."""
    ts, rgbs, ops = [np.zeros(0)], [np.zeros((0, 3))], [np.zeros(0)]
    for iso in isos:
        t_cross = iso_crossings(t_in, t_out, s_in, s_out, contiguous, iso.value)
        j = np.nonzero(~np.isnan(t_cross))[0]
        color = tf_color(iso.value) if iso.color is None else np.array(iso.color)
        factor, specular = lighting(shade, normals[j], d)
        ts.append(t_cross[j])
        rgbs.append(iso.opacity * (factor[:, None] * color + specular[:, None]))
        ops.append(np.full(len(j), iso.opacity))
    return np.concatenate(ts), np.concatenate(rgbs), np.concatenate(ops)


def first_surface_hit(surfaces, shade, o, d, keep):
    """(t, rgb, opacity) arrays of the first hit of SURFACES whose depth passes KEEP(t) (a mask), or empty ones;
    equal depths go to the first surface's lowest triangle (the kernels' lowest triangle id)."""
    best_t, best = np.inf, None
    for surf in surfaces:
        t, n = surface_hits(surf, o, d, smooth=shade is not None)
        ok = np.nonzero(keep(t))[0]
        if len(ok) and t[ok].min() < best_t:
            k = ok[np.argmin(t[ok])]
            best_t, best = t[k], (surf.color, n[k])
    if best is None:
        return np.zeros(0), np.zeros((0, 3)), np.zeros(0)
    factor, specular = lighting(shade, best[1][None], d)
    return np.array([best_t]), factor[:, None] * np.array(best[0]) + specular[:, None], np.ones(1)


def layered(piece_t, rgb, depth, lt, lrgb, lop):
    """Volume pieces (ray order; PIECE_T the start of each one's segment) and layers (depth LT, premultiplied
    LRGB, opacity LOP) merged front to back and cut after the first opaque layer: (rgb, depth, hit), the optical
    depth of a layer being -log(1 - opacity) and HIT the first opaque layer's depth (+inf if none).

    A layer goes before the pieces starting at its depth; the pieces keep their order (lexsort is stable)."""
    key = np.concatenate([piece_t, lt])
    kind = np.concatenate([np.ones(len(piece_t)), np.zeros(len(lt))])
    order = np.lexsort((kind, key))
    with np.errstate(divide="ignore"):
        layer_depth = -np.log1p(-lop)
    rgb = np.concatenate([rgb, lrgb])[order]
    depth = np.concatenate([depth, layer_depth])[order]
    opaque = np.nonzero(np.concatenate([np.zeros(len(piece_t)), lop])[order] == 1.0)[0]
    if not len(opaque):
        return rgb, depth, np.inf
    return rgb[:opaque[0] + 1], depth[:opaque[0] + 1], key[order][opaque[0]]


def split_at(a, b, lt):
    """Sub-segments of the disjoint segments [a, b] (ray order) split at every depth of LT strictly inside one:
    (segment of each, t0, t1), in ray order."""
    j = np.maximum(np.searchsorted(a, lt, side="right") - 1, 0)
    inside = (lt > a[j]) & (lt < b[j]) if len(a) else np.zeros(len(lt), dtype=bool)
    node_seg = np.concatenate([np.arange(len(a)), j[inside], np.arange(len(a))])
    node_t = np.concatenate([a, lt[inside], b])
    order = np.lexsort((node_t, node_seg))
    node_seg, node_t = node_seg[order], node_t[order]
    pair = np.nonzero((node_seg[1:] == node_seg[:-1]) & (node_t[1:] > node_t[:-1]))[0]
    return node_seg[pair], node_t[pair], node_t[pair + 1]
