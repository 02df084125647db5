"""Opaque surfaces in the volume (`--surface FILE`, `--walls`): triangles read by trimesh, held on the device,
and each band's first hits (cl/vf_surface.cl), the depth where every ray stops and the colour behind it.

VTK calls this intermixed geometry: each ray integrates the volume up to the surface's first hit, then the
surface's (headlight-shaded) colour is composited behind what the ray gathered. Exact in the kernels'
precision: the walk ends inside the tet the surface cuts, at the hit depth, with the tet's linear scalar
there (cl/vf_tet.h)."""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from .errors import InputError, UsageError

DEFAULT_COLOR = (0.85, 0.85, 0.82)   # a light warm grey: reads against viridis' dark and bright ends


@dataclasses.dataclass
class Surface:
    """Triangles in world coordinates (float64 (n, 3) vertices, (f, 3) vertex indices) and their colour; NORMALS
    (n, 3) per vertex where the surface has its own (a file's, a trimesh's): `--shade` interpolates them across
    each triangle (smooth shading), else each triangle's flat normal."""

    vertices: np.ndarray
    triangles: np.ndarray
    color: tuple = DEFAULT_COLOR
    sources: tuple = ()
    normals: np.ndarray | None = None

    def __post_init__(self):
        self.vertices = np.asarray(self.vertices, np.float64).reshape(-1, 3)
        self.triangles = np.asarray(self.triangles, np.int64).reshape(-1, 3)
        if len(self.triangles) and (self.triangles.min() < 0 or self.triangles.max() >= len(self.vertices)):
            raise InputError("surface triangle indices out of range", ", ".join(self.sources) or "<arrays>")
        if not np.isfinite(self.vertices).all():
            raise InputError("surface vertices are not finite", ", ".join(self.sources) or "<arrays>")
        if self.normals is not None:
            self.normals = np.asarray(self.normals, np.float64).reshape(-1, 3)
            if len(self.normals) != len(self.vertices) or not np.isfinite(self.normals).all():
                raise InputError("surface normals must be finite, one per vertex",
                                 ", ".join(self.sources) or "<arrays>")
        color = tuple(float(c) for c in self.color)
        if len(color) != 3 or not all(0.0 <= c <= 1.0 for c in color):
            raise UsageError("--surface-color takes R G B in [0, 1]", " ".join(map(str, self.color)))
        self.color = color

    def __len__(self) -> int:
        return len(self.triangles)

    @classmethod
    def join(cls, parts, color=DEFAULT_COLOR) -> Surface:
        """One surface of PARTS (Surface objects), their vertices renumbered."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls(np.zeros((0, 3)), np.zeros((0, 3), np.int64), color)
        base = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
        normals = (np.concatenate([p.normals for p in parts]) if all(p.normals is not None for p in parts)
                   else None)   # smooth only where every part has its normals
        return cls(np.concatenate([p.vertices for p in parts]),
                   np.concatenate([p.triangles + b for p, b in zip(parts, base)]), color,
                   tuple(s for p in parts for s in p.sources), normals)


def read(path, color=DEFAULT_COLOR) -> Surface:
    """The triangles of a surface file trimesh reads (STL, OBJ, PLY, OFF, glTF/GLB, ...); a scene's meshes are
    joined in their world placement. One-line errors naming the file."""
    import trimesh

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise InputError("surface file not found", path)
    try:
        loaded = trimesh.load(path, process=False)   # one mesh keeps the file's normals; a scene is joined
        if not isinstance(loaded, trimesh.Trimesh):
            loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:   # trimesh raises what its loaders raise: one line, naming the file
        raise InputError(f"cannot read surface: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}",
                         path) from None
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3 or not len(faces):
        raise InputError("surface has no triangles", path)
    return Surface(np.asarray(loaded.vertices, np.float64), faces, color, (path,), _own_normals(loaded))


def _own_normals(mesh) -> np.ndarray | None:
    """A trimesh's vertex normals where it holds its own (read from its file, or given to it), else None: trimesh
    computes them on demand otherwise, which would be no more than flat shading averaged."""
    cache = getattr(mesh, "_cache", None)
    try:
        has = cache is not None and "vertex_normals" in cache
    except TypeError:   # a trimesh whose cache does not say
        has = False
    return np.asarray(mesh.vertex_normals, np.float64) if has else None


def as_surface(spec, color=DEFAULT_COLOR) -> Surface | None:
    """A Surface from SPEC: None, a path, a Surface, a trimesh.Trimesh, a (vertices, triangles) pair, or a list
    of those (joined)."""
    if spec is None:
        return None
    if isinstance(spec, Surface):
        return dataclasses.replace(spec, color=color) if color != DEFAULT_COLOR else spec
    if isinstance(spec, (str, os.PathLike)):
        return read(spec, color)
    if hasattr(spec, "vertices") and hasattr(spec, "faces"):
        return Surface(np.asarray(spec.vertices), np.asarray(spec.faces), color, ("<trimesh>",), _own_normals(spec))
    if isinstance(spec, tuple) and len(spec) == 2 and not isinstance(spec[0], (str, os.PathLike)):
        return Surface(spec[0], spec[1], color)
    if isinstance(spec, (list, tuple)):
        return Surface.join([as_surface(s) for s in spec], color)
    raise UsageError(f"surface must be a file, (vertices, triangles), a trimesh.Trimesh or a list, not "
                     f"{type(spec).__name__}")


class DeviceSurface:
    """A Surface on one pipeline's device: vertices centred like the mesh (device = world - shift) in the
    kernels' reals, triangles as int4; `hits` runs the three passes of vf_surface.cl over a band."""

    def __init__(self, surface: Surface, pipeline):
        import pyopencl as cl

        self.surface, self.pipeline = surface, pipeline
        dtype = pipeline.precision.dtype
        world = np.zeros((max(len(surface.vertices), 1), 4), dtype)
        world[:len(surface.vertices), :3] = surface.vertices - pipeline.device_mesh.shift
        tris = np.zeros((max(len(surface), 1), 4), np.int32)
        tris[:len(surface), :3] = surface.triangles
        mf = cl.mem_flags
        ctx = pipeline.ctx
        self.world = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=world)
        normals = np.zeros_like(world)   # the vertices' own normals (smooth shading under --shade), else zeros
        if surface.normals is not None:
            normals[:len(surface.vertices), :3] = surface.normals
        self.normals = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=normals)
        self.smooth = np.int32(surface.normals is not None)
        self.tris = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=tris)
        self.n_vertices, self.n_tris = len(surface.vertices), len(surface)
        self.nbytes = world.nbytes + tris.nbytes
        make = cl.cltypes.make_double4 if pipeline.precision.double else cl.cltypes.make_float4
        self.color = make(*surface.color, 0.0)   # the kernel's real4 argument, by value

    @classmethod
    def of(cls, surface: Surface | None, pipeline, current: DeviceSurface | None) -> DeviceSurface | None:
        """SURFACE on PIPELINE's device: CURRENT when it holds that very surface, None for no surface."""
        if surface is None or not len(surface):
            return None
        return current if current is not None and current.surface is surface else cls(surface, pipeline)

    def hits(self, launcher, cam_buf, camera):
        """(surf_t, surf_c) device buffers of CAMERA's band: each pixel's first hit depth (+inf: none) and its
        colour (rgb, 1 where hit)."""
        from . import kernels

        p = self.pipeline
        projected_buf = None if camera.perspective else self.project(launcher, cam_buf)
        prog = p.program("vf_surface.cl")
        npix = camera.width * camera.height
        pool = p.pool
        depth = pool.pooled("surf_depth", 4 * npix)
        pick = pool.pooled("surf_pick", 4 * npix)
        surf_t = pool.pooled("surf_t", p.precision.real_bytes * npix)
        surf_c = pool.pooled("surf_c", p.precision.vec4_bytes * npix)
        launcher.fill("surface", depth, np.uint32(0xFFFFFFFF), 4 * npix)
        launcher.fill("surface", pick, np.int32(np.iinfo(np.int32).max), 4 * npix)
        verts = projected_buf if projected_buf is not None else self.world
        n = np.int32(self.n_tris)
        gs = -(-max(self.n_tris, 1) // 64) * 64
        cut = p.clip.args() if p.clip is not None else ()   # only what the clip planes keep is hit (VF_CLIP)
        for which in (0, 1):   # the nearest depth, then the triangle that has it
            launcher.launch("surface", kernels.kernel(prog, "surface_hits"), gs, 64, cam_buf, self.world, verts,
                            self.tris, n, np.int32(which), depth, pick, *cut)
        from .look import shade_args

        launcher.launch("surface", kernels.kernel(prog, "surface_shade"), -(-npix // 64) * 64, 64, cam_buf,
                        self.world, verts, self.tris, np.int32(npix), pick, self.color, surf_t, surf_c,
                        *shade_args(p.shade, p.precision), *((self.normals, self.smooth) if p.shade else ()), *cut)
        return surf_t, surf_c

    def project(self, launcher, cam_buf):
        """The vertices in the camera frame (project_vertices): what orthographic rays read."""
        from . import kernels

        p = self.pipeline
        out = p.pool.pooled("surf_proj", p.precision.vec4_bytes * max(self.n_vertices, 1))
        launcher.launch("projection", kernels.kernel(p.program("vf_render.cl"), "project_vertices"),
                        -(-max(self.n_vertices, 1) // 64) * 64, 64, cam_buf, self.world, np.int32(self.n_vertices),
                        out)
        return out
