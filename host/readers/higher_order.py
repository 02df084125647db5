"""Higher-order cells subdivided into linear ones through all their nodes (their data rendered, not the corners').

Each cell's nodes sit on a lattice of its reference element (VTK's parametric coordinates times the
order p): a hexahedron's {0..p}^3, a tetrahedron's x+y+z <= p, a wedge's triangle x+y <= p times
{0..pz}. The lattice cells are the sub-cells: p^3 small hexahedra, the p^3 tetrahedra of the
edgewise (Freudenthal) subdivision, p^2*pz small wedges. Serendipity cells (20-node hexahedron,
15-node wedge, 13-node pyramid) lack the face centres (and the hexahedron its body centre); those
nodes are made from the serendipity shape functions at that point, once per face, shared by the two
cells on it, so that neighbours see the same face nodes and the split stays conforming.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

__all__ = ["Scheme", "scheme_for", "lattice_scheme", "subdivide", "QUADRATIC"]

_CORNERS = [(0, 0, 0), (2, 0, 0), (2, 2, 0), (0, 2, 0), (0, 0, 2), (2, 0, 2), (2, 2, 2), (0, 2, 2)]
_HEX20 = _CORNERS + [(1, 0, 0), (2, 1, 0), (1, 2, 0), (0, 1, 0), (1, 0, 2), (2, 1, 2), (1, 2, 2), (0, 1, 2),
                     (0, 0, 1), (2, 0, 1), (2, 2, 1), (0, 2, 1)]
_HEX_SIDES = [(0, 1, 1), (2, 1, 1), (1, 0, 1), (1, 2, 1)]
_WEDGE15 = [(0, 0, 0), (2, 0, 0), (0, 2, 0), (0, 0, 2), (2, 0, 2), (0, 2, 2), (1, 0, 0), (1, 1, 0), (0, 1, 0),
            (1, 0, 2), (1, 1, 2), (0, 1, 2), (0, 0, 1), (2, 0, 1), (0, 2, 1)]
# VTK's quadratic cells: (family, p, pz, node lattice coordinates) -- VTK's parametric coordinates x 2
# (tests/test_cells.py checks them against vtkCell.GetParametricCoords).
QUADRATIC = {
    24: ("tet", 2, 2, [(0, 0, 0), (2, 0, 0), (0, 2, 0), (0, 0, 2), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1),
                       (1, 0, 1), (0, 1, 1)]),  # VTK_QUADRATIC_TETRA
    25: ("hex", 2, 2, _HEX20),  # VTK_QUADRATIC_HEXAHEDRON
    29: ("hex", 2, 2, _HEX20 + _HEX_SIDES + [(1, 1, 0), (1, 1, 2), (1, 1, 1)]),  # VTK_TRIQUADRATIC_HEXAHEDRON
    33: ("hex", 2, 2, _HEX20 + _HEX_SIDES),  # VTK_BIQUADRATIC_QUADRATIC_HEXAHEDRON
    26: ("wedge", 2, 2, _WEDGE15),  # VTK_QUADRATIC_WEDGE
    31: ("wedge", 2, 1, [(x, y, z // 2) for x, y, z in _WEDGE15[:12]]),  # VTK_QUADRATIC_LINEAR_WEDGE
    32: ("wedge", 2, 2, _WEDGE15 + [(1, 0, 1), (1, 1, 1), (0, 1, 1)]),  # VTK_BIQUADRATIC_QUADRATIC_WEDGE
}
_HEX_ORDER = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]


@dataclass
class Scheme:
    """How one cell type becomes linear cells: nodes to add, then the sub-cells over all nodes."""

    nodes: int  # nodes in the file's cell
    synth: list  # per added node: (face corner locals or None for a body node, source locals, weights)
    subcells: dict  # linear cell name -> (k, nverts) local node indices (added nodes numbered from `nodes`)
    unused: int = 0  # nodes of the file's cell that no sub-cell uses (the triquadratic pyramid's)


def _lattice(family: str, p: int, pz: int):
    if family == "hex":
        return list(itertools.product(range(p + 1), repeat=3))
    if family == "tet":
        return [c for c in itertools.product(range(p + 1), repeat=3) if sum(c) <= p]
    return [(x, y, z) for x in range(p + 1) for y in range(p + 1 - x) for z in range(pz + 1)]


def _subcells(family: str, p: int, pz: int):
    """Lattice coordinates of the sub-cells: {linear name: (k, nverts, 3)}."""
    if family == "hex":
        cubes = itertools.product(range(p), repeat=3)
        return {"hexahedron": np.array([[np.add(c, o) for o in _HEX_ORDER] for c in cubes])}
    if family == "tet":
        # Edgewise subdivision: with (a, b, c) = (x, x+y, x+y+z) the tet is 0 <= a <= b <= c <= p, a Kuhn simplex;
        # the Freudenthal split of the unit cubes keeps p^3 simplices inside it. Faces see the unique split of a
        # triangle lattice into p^2 triangles, so neighbours agree.
        tets = []
        for cube in itertools.product(range(p), repeat=3):
            for perm in itertools.permutations(range(3)):
                v = [np.array(cube)]
                for axis in perm:
                    v.append(v[-1] + np.eye(3, dtype=int)[axis])
                if all(a <= b <= c for a, b, c in v):
                    tets.append([(a, b - a, c - b) for a, b, c in v])
        return {"tetra": np.array(tets)}
    tris = [[(i, j), (i + 1, j), (i, j + 1)] for i in range(p) for j in range(p - i)]
    tris += [[(i + 1, j), (i + 1, j + 1), (i, j + 1)] for i in range(p - 1) for j in range(p - 1 - i)]
    return {"wedge": np.array([[(x, y, k + dz) for dz in (0, 1) for x, y in t] for t in tris for k in range(pz)])}


def _serendipity(family: str, c):
    """(face corner lattice points or None, source lattice points, weights) of a node a quadratic cell lacks."""
    c = np.array(c)
    if family == "hex" and (c == 1).all():  # body centre of the 20-node hexahedron: N = -1/4 corners, 1/4 edges
        corners = [tuple(x) for x in np.array(_CORNERS)]
        edges = [x for x in _HEX20[8:]]
        return None, corners + edges, [-0.25] * 8 + [0.25] * 12
    if family == "hex":  # a face centre: quad8's N = -1/4 at the corners, 1/2 at the mid-edges
        u, w = (np.eye(3, dtype=int)[a] for a in np.flatnonzero(c == 1))
    else:  # the wedge's quad faces at z = 1: triangle edge (A, B) times z
        ends = [np.array(q) for q in ((0, 0), (2, 0), (0, 2))]
        a, b = next((q, r) for q, r in itertools.combinations(ends, 2) if ((q + r) == 2 * c[:2]).all())
        u, w = np.array([*((a - b) // 2), 0]), np.array([0, 0, 1])
    corners = [tuple(c + su * u + sw * w) for su in (-1, 1) for sw in (-1, 1)]
    mids = [tuple(c + s * d) for d in (u, w) for s in (-1, 1)]
    return corners, corners + mids, [-0.25] * 4 + [0.5] * 4


def lattice_scheme(family: str, p: int, pz: int, coords) -> Scheme:
    """The Scheme of a cell whose node i sits at lattice point coords[i]."""
    coords = [tuple(int(x) for x in c) for c in coords]
    index = {c: i for i, c in enumerate(coords)}
    synth = []
    for c in _lattice(family, p, pz):
        if c in index:
            continue
        if p != 2:
            raise ValueError(f"{family} of order {p}: lattice node {c} missing")
        corners, src, weights = _serendipity(family, c)
        index[c] = len(coords) + len(synth)
        synth.append((None if corners is None else [index[x] for x in corners], [index[x] for x in src], weights))
    subs = {name: np.vectorize(lambda *x: index[x])(*np.moveaxis(cells, -1, 0))
            for name, cells in _subcells(family, p, pz).items()}
    return Scheme(len(coords), synth, subs)


# Quadratic pyramid: 0-3 base, 4 apex, 5-8 base edges, 9-12 edges to the apex, 13 base centre (the 19-node
# pyramid has it; the 13-node one gets it from quad8). Six half-size pyramids (one per base corner, one at the
# apex, one upside down onto the base centre) and four tets fill it (volumes 6 x 1/8 + 4 x 1/16).
_PYRAMID_SUBS = {
    "pyramid": np.array([[0, 5, 13, 8, 9], [5, 1, 6, 13, 10], [13, 6, 2, 7, 11], [8, 13, 7, 3, 12],
                         [9, 10, 11, 12, 4], [9, 10, 11, 12, 13]]),
    "tetra": np.array([[5, 9, 10, 13], [6, 10, 11, 13], [7, 11, 12, 13], [8, 12, 9, 13]]),
}
# The 19-node pyramid also has its body centre (18), on the axis inside the upside-down pyramid: that one
# becomes a pyramid and four tets coned from it. Its four triangle-face centres (14-17) stay unused: a
# neighbour without them (a 10-node tet, an 18-node wedge) cuts the shared triangle into 4, not 6, and
# using them would break the conforming split.
_PYRAMID19_SUBS = {
    "pyramid": np.vstack([_PYRAMID_SUBS["pyramid"][:5], [[9, 10, 11, 12, 18]]]),
    "tetra": np.vstack([_PYRAMID_SUBS["tetra"], [[9, 10, 13, 18], [10, 11, 13, 18], [11, 12, 13, 18],
                                                 [12, 9, 13, 18]]]),
}


def scheme_for(vtk_type: int, nodes: int, lagrange=None) -> Scheme | None:
    """The Scheme of a VTK higher-order cell type with `nodes` nodes; `lagrange(vtk_type, nodes)` gives
    (family, p, pz, coords) for Lagrange cells (from VTK). None: not a type subdivided here."""
    if vtk_type in (27, 37):  # VTK_QUADRATIC_PYRAMID, VTK_TRIQUADRATIC_PYRAMID
        if vtk_type == 27:
            synth = [([0, 1, 2, 3], [0, 1, 2, 3, 5, 6, 7, 8], [-0.25] * 4 + [0.5] * 4)]
            return Scheme(13, synth, _PYRAMID_SUBS)
        return Scheme(19, [], _PYRAMID19_SUBS, unused=4)  # its four triangle centres: not used
    if vtk_type in QUADRATIC:
        family, p, pz, coords = QUADRATIC[vtk_type]
        return lattice_scheme(family, p, pz, coords)
    if vtk_type in (71, 72, 73) and lagrange is not None:
        return lattice_scheme(*lagrange(vtk_type, nodes))
    return None


def subdivide(scheme: Scheme, conn: np.ndarray, next_id: int):
    """Sub-cells (global ids) of the cells `conn` (ncell, nodes), and the nodes added to them.

    Added nodes get provisional ids from `next_id` on; they come back as (keys (q, 4), ids (q,),
    sources (q, s), weights (s,)) so that the caller can merge the copies of one face's node.
    """
    ncell, m = len(conn), len(scheme.synth)
    full = np.empty((ncell, scheme.nodes + m), np.int64)
    full[:, : scheme.nodes] = conn
    added = []
    for s, (face, src, weights) in enumerate(scheme.synth):
        ids = next_id + s * ncell + np.arange(ncell)
        full[:, scheme.nodes + s] = ids
        if face is None:  # a body node belongs to its cell alone
            keys = np.column_stack([np.full((ncell, 3), -1), ids])
        else:
            keys = np.sort(conn[:, face], axis=1)
        added.append((keys, ids, conn[:, src], np.asarray(weights, np.float64)))
    subs = {name: full[:, local].reshape(-1, local.shape[1]) for name, local in scheme.subcells.items()}
    return subs, added
