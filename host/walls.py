"""Surfaces of a tetrahedral mesh: its boundary wound outward, the no-slip walls on it, their checks, and export
through trimesh."""

from __future__ import annotations

import dataclasses
import pathlib
import re

import numpy as np

from .errors import MeshError, OutputError, UsageError
from .mesh import FACE_VERTS, TetMesh, signed_volumes6
from .readers.base import vector_spec, vector_values

__all__ = ["Surface", "WALL_TOLERANCE", "FORMATS", "boundary", "walls", "surface_for", "parse_where", "closure",
           "check", "file_type", "export"]

# A wall point's speed is at most this fraction of the mesh's largest: the no-slip condition holds there. The
# PLOT3D solutions store exact zeros on their walls, so any small fraction finds the same faces.
WALL_TOLERANCE = 1e-6
# The point arrays the default wall rule reads, case folded: a vector array first, else a magnitude.
VELOCITY_VECTORS = ("velocity",)
VELOCITY_SCALARS = ("velocity_magnitude", "velocity")
# Suffixes trimesh writes as one file of one mesh (its gltf writes several files, dae needs pycollada).
FORMATS = {".ply": "ply", ".stl": "stl", ".obj": "obj", ".off": "off", ".glb": "glb"}
_OPS = {"<=": np.less_equal, ">=": np.greater_equal, "==": np.equal, "<": np.less, ">": np.greater}
# ARRAY OP VALUE: the name is everything before the operator (NAME:K for a vector's component included).
_WHERE = re.compile(r"^\s*(?P<name>[^<>=!]*?)\s*(?P<op><=|>=|==|<|>)\s*(?P<value>[^<>=!]*?)\s*$")


@dataclasses.dataclass(frozen=True)
class Surface:
    """Triangles of a prepared mesh's boundary, each counter-clockwise seen from outside the mesh."""

    vertices: np.ndarray    # (k, 3) float64 world positions (the device's are these minus TetMesh.shift)
    triangles: np.ndarray   # (f, 3) int64 into vertices
    # in the mesh's own numbering (TetMesh.user_half_faces, user_points), whatever the device's memory order
    half_faces: np.ndarray  # (f,) int64, sorted: the TetMesh's boundary half-face t*4+i each triangle is
    point_ids: np.ndarray   # (k,) int64, sorted: the TetMesh's point each vertex is
    rule: str               # what chose the triangles, for messages: "boundary", "walls: ..."


def _outward(tm: TetMesh, half_faces: np.ndarray) -> np.ndarray:
    """(f, 3) int64 vertex ids of HALF_FACES t*4+i: FACE_VERTS winds them outward for tets prepare() oriented."""
    h = np.asarray(half_faces, np.int64)
    return np.asarray(tm.tets, np.int64)[(h >> 2)[:, None], FACE_VERTS[h & 3]]


def _surface(tm: TetMesh, half_faces: np.ndarray, rule: str) -> Surface:
    """HALF_FACES (the device's numbering) as a Surface holding only the points its triangles use, triangles and
    vertices in the order of the mesh's own numbering."""
    half = np.asarray(half_faces, np.int64)
    user = tm.user_half_faces(half)
    by_user = np.argsort(user, kind="stable")
    half, user = half[by_user], user[by_user]
    tris = _outward(tm, half)
    ids, first, inverse = np.unique(tm.user_points(tris), return_index=True, return_inverse=True)
    return Surface(np.ascontiguousarray(tm.positions[tris.ravel()[first]], np.float64),
                   inverse.reshape(-1, 3).astype(np.int64), user, ids.astype(np.int64), rule)


def _prepared(mesh, precision) -> TetMesh:
    return mesh if isinstance(mesh, TetMesh) else mesh.prepared(precision, warn=False)


def surface_for(mesh, walls: bool = False, where: str | None = None, *, precision=None) -> Surface:
    """The Surface to draw: MESH's whole boundary, or with WALLS its no-slip walls (see walls()), or the boundary
    faces whose three vertices satisfy WHERE ('ARRAY<=VALUE'). MESH is a vfray.Mesh (or, for the whole boundary,
    a TetMesh), prepared in PRECISION (single by default), whose orientation the triangles follow."""
    tm = _prepared(mesh, precision)
    half = np.asarray(tm.boundary, np.int64)
    if not walls and where is None:
        return _surface(tm, half, "boundary")
    raw = getattr(mesh, "raw", None)
    if raw is None:
        raise UsageError("walls need the mesh's point arrays: pass the vfray.Mesh, not its TetMesh")
    if tm.point_ids is None:
        raise UsageError("this TetMesh does not say which raw point each of its points is", tm.source)
    keep, rule = _wall_points(raw, tm, where)
    return _surface(tm, half[keep[_outward(tm, half)].all(axis=1)], f"walls: {rule}")


def boundary(tm: TetMesh) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (k, 3) float64 world positions, triangles (f, 3) int64): TM's boundary faces wound outward,
    with only the points they use."""
    s = surface_for(tm)
    return s.vertices, s.triangles


def walls(mesh, where: str | None = None, *, precision=None) -> tuple[np.ndarray, np.ndarray]:
    """boundary()'s (vertices, triangles) of the no-slip walls of MESH (a vfray.Mesh): the boundary faces whose
    three vertices have |velocity| <= WALL_TOLERANCE * its largest over the mesh's points (the point array
    'velocity', a vector, else 'velocity_magnitude' or 'velocity', names case folded). WHERE = 'ARRAY<=VALUE'
    (or >=, <, >, ==; ARRAY a point array, NAME:K a vector's component) takes the faces whose three vertices
    satisfy it instead, for a mesh without velocity."""
    s = surface_for(mesh, True, where, precision=precision)
    return s.vertices, s.triangles


def parse_where(expr: str) -> tuple[str, str, float]:
    """(array, operator, value) of 'ARRAY<=VALUE' (operators <=, >=, <, >, ==), read without eval."""
    m = _WHERE.match(str(expr))
    value = None
    if m and m["name"]:
        try:
            value = float(m["value"])
        except ValueError:
            pass
    if value is None or value != value:
        raise UsageError(f"'{expr}' is not ARRAY<=VALUE (operators <=, >=, <, >, ==; VALUE a number)",
                         "--walls-where")
    return m["name"], m["op"], value


def _point_array(raw, name: str, tm: TetMesh) -> tuple[str, np.ndarray]:
    """(name, float64 values at TM's points) of the raw point array NAME (case folded) or vector spec NAME:K."""
    names = list(raw.point_data)
    hits = [k for k in names if k == name] or [k for k in names if k.lower() == name.lower()]
    if len(hits) == 1:
        values = np.asarray(raw.point_data[hits[0]], np.float64)
        found = hits[0]
    elif (spec := vector_spec(raw.vectors, name, raw.source)) is not None:
        found, arr, comp = spec
        values = vector_values(arr, comp)
    else:
        comps = [f"{k}:0..{v.shape[1] - 1}" for k, v in raw.vectors.items()]
        cells = f"; cell arrays ({', '.join(raw.cell_data)}) do not select faces" if raw.cell_data else ""
        raise MeshError(f"unknown point array '{name}'; available: {', '.join(names + comps) or 'none'}{cells}",
                        raw.source)
    return found, values[tm.point_ids]


def _velocity(raw, tm: TetMesh) -> tuple[str, np.ndarray]:
    """(name, |velocity| at TM's points) for the default wall rule; none is a MeshError pointing to where=."""
    for k, arr in raw.vectors.items():
        if k.lower() in VELOCITY_VECTORS:
            return f"|{k}|", vector_values(arr, None)[tm.point_ids]
    for target in VELOCITY_SCALARS:
        hits = [k for k in raw.point_data if k.lower() == target]
        if hits:
            return f"|{hits[0]}|", np.abs(np.asarray(raw.point_data[hits[0]], np.float64))[tm.point_ids]
    names = [*raw.point_data, *raw.vectors]
    raise MeshError(f"walls need a velocity point array (velocity or velocity_magnitude), and the mesh has "
                    f"{'only ' + ', '.join(names) if names else 'no point arrays'}: choose the wall points with "
                    "--walls-where ARRAY<=VALUE", raw.source)


def _wall_points(raw, tm: TetMesh, where: str | None) -> tuple[np.ndarray, str]:
    """(n,) bool over TM's points: those on a wall (the velocity rule, or WHERE), and the rule in words."""
    if where is None:
        name, speed = _velocity(raw, tm)
        with np.errstate(invalid="ignore"):
            top = float(np.nanmax(speed)) if np.isfinite(speed).any() else np.nan
        if not np.isfinite(top):
            raise MeshError(f"walls: {name} has no finite value at the mesh's points", raw.source)
        limit = WALL_TOLERANCE * top
        with np.errstate(invalid="ignore"):   # NaN speed: not a wall
            return speed <= limit, f"{name} <= {WALL_TOLERANCE:g} * {top:.6g}"
    name, op, value = parse_where(where)
    found, values = _point_array(raw, name, tm)
    with np.errstate(invalid="ignore"):
        return _OPS[op](values, value), f"{found} {op} {value:g}"


def closure(vertices, triangles) -> dict:
    """Is the triangle set closed and consistently wound, and what volume does it enclose.

    closed: every edge is on exactly two triangles; consistent: every edge on two or more is traversed as often in
    each direction (so, once each way on a closed surface); volume: the divergence theorem, sum over triangles of
    det[p0, p1, p2] / 6 in float64, positive for a closed surface wound outward (about the vertices' box centre,
    so that far from the origin it does not cancel; only a consistent closed set has a volume that means this).
    """
    p = np.asarray(vertices, np.float64)
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    a = t.ravel()
    b = t[:, [1, 2, 0]].ravel()          # the directed edges a -> b of each triangle
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * (int(t.max(initial=-1)) + 1) + hi
    edges, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    net = np.bincount(inverse.ravel(), weights=np.where(a < b, 1, -1), minlength=len(edges))
    shared = counts >= 2
    misoriented = int((shared & (net != 0)).sum())
    if len(t):
        c = p[t] - 0.5 * (p.min(axis=0) + p.max(axis=0))
        volume = float(np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])).sum()) / 6.0
    else:
        volume = 0.0
    return {"faces": int(len(t)), "vertices": int(len(p)), "edges": int(len(edges)),
            "open_edges": int((counts == 1).sum()), "nonmanifold_edges": int((counts > 2).sum()),
            "misoriented_edges": misoriented, "closed": bool(len(t) and (counts == 2).all()),
            "consistent": misoriented == 0, "volume": volume}


def check(tm: TetMesh) -> dict:
    """closure() of TM's boundary, with the sum of its tets' |volumes| (float64, world positions: tets_volume) and
    the relative difference |enclosed - tets| / tets (rel_diff): the boundary of a consistently oriented tet mesh
    encloses exactly its tets, holes and cavities included, so only rounding (or tets oriented against their
    float64 sign) parts them; a boundary wound inconsistently has no volume that means this."""
    d = closure(*boundary(tm))
    six = signed_volumes6(np.asarray(tm.positions, np.float64) - tm.shift, tm.tets)
    tets = float(np.abs(six).sum()) / 6.0
    d["tets_volume"] = tets
    # None: tets of no volume at all (every one flat) enclosing some, a difference no ratio measures
    d["rel_diff"] = abs(d["volume"] - tets) / tets if tets > 0 else (0.0 if d["volume"] == 0 else None)
    return d


def file_type(path) -> str:
    """trimesh's file type for PATH's suffix; one it cannot write as one file is an OutputError."""
    suffix = pathlib.Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise OutputError(f"cannot write a surface as '{suffix or 'no suffix'}': give a file ending in "
                          f"{', '.join(FORMATS)}", str(path))
    return FORMATS[suffix]


def export(path, vertices, triangles) -> pathlib.Path:
    """Write the triangles to PATH in the format its suffix names (FORMATS), through trimesh, whole or not at all
    (a temporary file renamed). The vertices are written as given: trimesh neither merges nor reorders them."""
    import trimesh

    from .output import atomic_path, check_writable

    kind = file_type(path)
    path = check_writable(path)
    mesh = trimesh.Trimesh(np.asarray(vertices, np.float64), np.asarray(triangles, np.int64), process=False)
    try:
        with atomic_path(path) as tmp:
            mesh.export(tmp, file_type=kind)
    except OSError as exc:
        raise OutputError(f"cannot write surface: {exc.strerror or exc}", str(path)) from None
    return path
