"""The readers' test corpus, tests/data/readers/ (scripts/make_reader_corpus runs this with the folder first)."""

import pathlib
import sys

import numpy as np
from vtkmodules import vtkCommonDataModel as dm
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonCore import vtkIdList, vtkPoints
from vtkmodules.vtkIOLegacy import vtkStructuredGridWriter, vtkUnstructuredGridWriter
from vtkmodules.vtkIOParallelXML import vtkXMLPUnstructuredGridWriter
from vtkmodules.vtkIOXML import vtkXMLStructuredGridWriter, vtkXMLUnstructuredGridWriter

out = pathlib.Path(sys.argv[1])
if out.exists() and any(out.iterdir()) and "--overwrite" not in sys.argv[2:]:
    sys.exit(f"scripts/make_reader_corpus: {out} exists; pass --overwrite to replace it")
out.mkdir(parents=True, exist_ok=True)
for old in out.iterdir():
    old.unlink()

HEX = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)


def temperature(p):  # nonlinear, so the data at mid-edge nodes matters
    return 1.0 + p[:, 0] + 0.5 * p[:, 1] ** 2 + 0.3 * np.sin(2.0 * p[:, 2])


def add_point_data(grid, pts, constant=True):
    pd = grid.GetPointData()
    for name, arr in (("temperature", temperature(pts)),
                      ("velocity", np.stack([pts[:, 1], -pts[:, 0], 0.5 + pts[:, 2]], 1))):
        a = numpy_to_vtk(np.ascontiguousarray(arr), deep=True)
        a.SetName(name)
        pd.AddArray(a)
    if constant:  # a name with a space (legacy files write it as %20) and a value that never varies
        a = numpy_to_vtk(np.full(len(pts), 2.5), deep=True)
        a.SetName("const field")
        pd.AddArray(a)


def ugrid(pts, cells, cell_data=True, constant=True):
    """cells: list of (vtk type, ids) or (42, faces); points (n, 3)."""
    g = dm.vtkUnstructuredGrid()
    vp = vtkPoints()
    vp.SetData(numpy_to_vtk(np.ascontiguousarray(pts, float), deep=True))
    g.SetPoints(vp)
    for vtype, ids in cells:
        ids_list = vtkIdList()
        if vtype == 42:  # face stream: nfaces, (npts, ids...)...
            stream = [len(ids)] + [x for f in ids for x in (len(f), *f)]
        else:
            stream = list(ids)
        for x in stream:
            ids_list.InsertNextId(int(x))
        g.InsertNextCell(vtype, ids_list)
    add_point_data(g, pts, constant)
    if cell_data:
        a = numpy_to_vtk(np.arange(len(cells), dtype=np.int32) % 3, deep=True)
        a.SetName("material")
        g.GetCellData().AddArray(a)
    return g


def merge_points(pts):
    """Points made cell by cell (shared ones repeated) to unique ids, in order of first appearance."""
    key = np.round(pts, 9)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return pts[first[order]], rank[inverse.ravel()]


def shuffled(pts, cells, seed):
    """Renumber the points at random, so that the lowest-id rules meet every case."""
    perm = np.random.default_rng(seed).permutation(len(pts))
    new = np.empty_like(pts)
    new[perm] = pts
    return new, [(t, [perm[i] for i in ids] if t != 42 else [[perm[i] for i in f] for f in ids]) for t, ids in cells]


# -- the linear row: hexahedron | hexahedron or voxel | 2 wedges | 6 pyramids | 6 tets | hexahedron, + surfaces ----
def linear_row(voxel):
    pts, cells = [], []
    corner_ids = []
    for c in range(6):
        corner_ids.append([len(pts) + i for i in range(8)])
        pts += list(HEX + [c, 0, 0])
    pts.append([3.5, 0.5, 0.5])  # the pyramids' apex: cube 3's centre
    pts = np.array(pts) * [1.0, 0.8, 0.6]
    pts, rank = merge_points(pts)
    h = [rank[np.array(ids)] for ids in corner_ids]
    apex = rank[-1]
    cells.append((12, h[0]))
    cells.append((11, h[1][[0, 1, 3, 2, 4, 5, 7, 6]]) if voxel else (12, h[1]))  # voxel order: i, j, k fastest
    cells += [(13, h[2][[0, 1, 2, 4, 5, 6]]), (13, h[2][[0, 2, 3, 4, 6, 7]])]
    for q in [(0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]:
        cells.append((14, [*h[3][list(q)], apex]))
    cells.append((0, h[4]))  # cube 4 becomes tets below, once the ids are shuffled
    cells.append((12, h[5]))
    pts, cells = shuffled(pts, cells, 3)
    # cube 4 as plain tetra cells, cut by vfray's hexahedron rule so that its quads agree with its neighbours'
    from vfray.readers import split_hexahedra
    cube4 = next(ids for t, ids in cells if t == 0)
    tets = [(10, list(t)) for t in split_hexahedra(np.array([cube4]))]
    return pts, [c for c in cells if c[0] != 0] + tets


pts, cells = linear_row(voxel=True)  # meshio 5.3 drops voxels: this one is for VTK's readers
w = vtkXMLUnstructuredGridWriter()
w.SetInputData(ugrid(pts, cells))
w.SetFileName(str(out / "voxel_row.vtu"))
w.Write()
pts, cells = linear_row(voxel=False)
surface = [(9, cells[0][1][:4]), (5, cells[0][1][:3]), (1, [cells[0][1][0]])]  # 2-D and 0-D cells beside
linear = ugrid(pts, cells + surface)

# -- every format and encoding of the linear row -----------------------------------------------------------------
for version, name in ((42, "4.2"), (51, "5.1")):
    for binary in (False, True):
        w = vtkUnstructuredGridWriter()
        w.SetInputData(linear)
        w.SetFileVersion(version)
        w.SetFileTypeToBinary() if binary else w.SetFileTypeToASCII()
        w.SetFileName(str(out / f"linear_legacy{name}_{'binary' if binary else 'ascii'}.vtk"))
        w.Write()
modes = {"ascii": ("Ascii", None, None), "binary": ("Binary", None, None), "appended_raw": ("Appended", False, None),
         "appended_base64": ("Appended", True, None), "zlib": ("Appended", False, "ZLib"),
         "lz4": ("Binary", None, "LZ4"), "lzma": ("Appended", True, "LZMA")}
for tag, (mode, encode, comp) in modes.items():
    w = vtkXMLUnstructuredGridWriter()
    w.SetInputData(linear)
    getattr(w, f"SetDataModeTo{mode}")()
    if encode is not None:
        w.SetEncodeAppendedData(encode)
    getattr(w, f"SetCompressorTypeTo{comp or 'None'}")()
    if tag == "zlib":
        w.SetHeaderTypeToUInt64()
    w.SetFileName(str(out / f"linear_{tag}.vtu"))
    w.Write()
# ghost cells, as a parallel writer marks the copies of a neighbour piece's cells: one hexahedron twice
ghost = ugrid(pts, cells + surface + [cells[0]])
g = np.zeros(len(cells) + len(surface) + 1, np.uint8)
g[-1] = 1  # vtkDataSetAttributes::DUPLICATECELL
a = numpy_to_vtk(g, deep=True)
a.SetName("vtkGhostType")
ghost.GetCellData().AddArray(a)
w = vtkXMLUnstructuredGridWriter()
w.SetInputData(ghost)
w.SetFileName(str(out / "linear_ghost.vtu"))
w.Write()
w = vtkXMLPUnstructuredGridWriter()
w.SetInputData(linear)
w.SetNumberOfPieces(1)
w.SetFileName(str(out / "linear.pvtu"))
w.Write()

# two pieces, each with its own copy of the points on their common faces (as a parallel run writes them)
halves = [[c for c in cells if min(pts[c[1]][:, 0]) < 2.5], [c for c in cells if min(pts[c[1]][:, 0]) >= 2.5]]
sources = []
for k, half in enumerate(halves):
    used = np.unique(np.concatenate([np.asarray(c[1]) for c in half]))
    local = np.full(len(pts), -1)
    local[used] = np.arange(len(used))
    w = vtkXMLUnstructuredGridWriter()
    w.SetInputData(ugrid(pts[used], [(t, local[np.asarray(ids)]) for t, ids in half]))
    sources.append(f"linear_2pieces_{k}.vtu")
    w.SetFileName(str(out / sources[-1]))
    w.Write()
header = (out / "linear.pvtu").read_text().split("    <Piece ")[0]
(out / "linear_2pieces.pvtu").write_text(header + "".join(f'    <Piece Source="{src}"/>\n' for src in sources)
                                         + "  </PUnstructuredGrid>\n</VTKFile>\n")

# legacy 3.0 (VTK >= 9 writes 4.2 or 5.1 only): the same mesh written by hand, ASCII, tets and hexahedra
t30 = ["# vtk DataFile Version 3.0", "vfray corpus: legacy 3.0", "ASCII", "DATASET UNSTRUCTURED_GRID",
       f"POINTS {len(pts)} double"] + [" ".join(repr(float(v)) for v in p) for p in pts]
vol = [c for c in cells if c[0] in (10, 12)]
t30 += [f"CELLS {len(vol)} {sum(len(c[1]) + 1 for c in vol)}"] + [" ".join(map(str, [len(c[1]), *c[1]])) for c in vol]
t30 += [f"CELL_TYPES {len(vol)}"] + [str(c[0]) for c in vol]
t30 += [f"POINT_DATA {len(pts)}", "SCALARS temperature double 1", "LOOKUP_TABLE default"]
t30 += [repr(float(v)) for v in temperature(pts)]
(out / "tets_hexes_legacy3.0_ascii.vtk").write_text("\n".join(t30) + "\n")

# -- structured grids: .vts (XML) and legacy STRUCTURED_GRID ----------------------------------------------------
dims = (4, 3, 3)
k, j, i = np.meshgrid(*(np.arange(d) for d in dims[::-1]), indexing="ij")
sp = np.stack([i.ravel(), j.ravel(), k.ravel()], 1).astype(float) * 0.5
sp[:, 2] += 0.1 * np.sin(sp[:, 0])  # curvilinear
sg = dm.vtkStructuredGrid()
sg.SetDimensions(*dims)
vp = vtkPoints()
vp.SetData(numpy_to_vtk(sp, deep=True))
sg.SetPoints(vp)
add_point_data(sg, sp)
for tag, (mode, encode, comp) in (("ascii", ("Ascii", None, None)), ("appended_zlib", ("Appended", False, "ZLib")),
                                  ("binary", ("Binary", None, None))):
    w = vtkXMLStructuredGridWriter()
    w.SetInputData(sg)
    getattr(w, f"SetDataModeTo{mode}")()
    if encode is not None:
        w.SetEncodeAppendedData(encode)
    getattr(w, f"SetCompressorTypeTo{comp or 'None'}")()
    w.SetFileName(str(out / f"grid_{tag}.vts"))
    w.Write()
w = vtkStructuredGridWriter()
w.SetInputData(sg)
w.SetFileTypeToBinary()
w.SetFileName(str(out / "grid_legacy5.1_binary.vtk"))
w.Write()

# -- prisms and polyhedra (VTK's readers only: meshio 5.3 has no reader for them) ------------------------------
def prism(k, z0, centre=(0.0, 0.0)):
    a = 2 * np.pi * np.arange(k) / k
    ring = np.stack([centre[0] + np.cos(a), centre[1] + np.sin(a)], 1)
    return np.vstack([np.column_stack([ring, np.full(k, z0)]), np.column_stack([ring, np.full(k, z0 + 1.0)])])


for k, vtype, name in ((5, 15, "penta_prism"), (6, 16, "hexa_prism")):
    p = np.vstack([prism(k, 0.0), prism(k, 1.0)])
    # a hexahedron on the side quad (0, 1, k+1, k) of the lower prism, pushed outwards
    q = p[[0, 1, k + 1, k]]
    outward = np.append((q[0, :2] + q[1, :2]) / 2, 0.0)
    outward /= np.linalg.norm(outward)
    hexa = np.vstack([q[[0, 1]], q[[1, 0]] + outward, q[[3, 2]], q[[2, 3]] + outward])
    allp, rank = merge_points(np.vstack([p, hexa]))
    ids = rank[: len(p)]
    hid = rank[len(p):]
    cs = [(vtype, ids[: 2 * k]), (vtype, ids[2 * k:]), (12, hid)]
    allp, cs = shuffled(allp, cs, k)
    w = vtkXMLUnstructuredGridWriter()
    w.SetInputData(ugrid(allp, cs))
    w.SetFileName(str(out / f"{name}.vtu"))
    w.Write()

# polyhedra: a cube and an octagonal prism as polyhedron cells beside a hexahedron; and a non-convex one
cube = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
p = np.vstack([HEX, HEX + [1, 0, 0], HEX + [0, 1, 0]])
allp, rank = merge_points(p)
c0, c1, c2 = rank[:8], rank[8:16], rank[16:]
cs = [(42, [[c0[i] for i in f] for f in cube]), (12, c1), (42, [[c2[i] for i in f] for f in cube])]
allp, cs = shuffled(allp, cs, 11)
w = vtkXMLUnstructuredGridWriter()
w.SetInputData(ugrid(allp, cs))
w.SetFileName(str(out / "polyhedra.vtu"))
w.Write()
w = vtkUnstructuredGridWriter()
w.SetInputData(ugrid(allp, cs))
w.SetFileTypeToBinary()
w.SetFileName(str(out / "polyhedra_legacy5.1_binary.vtk"))
w.Write()
# non-convex: a cube whose top face is pushed down in the middle (a tent of four triangles)
dent = np.vstack([HEX, [[0.5, 0.5, 0.4]]])
tops = [(4, 5, 8), (5, 6, 8), (6, 7, 8), (7, 4, 8)]
w = vtkXMLUnstructuredGridWriter()
w.SetInputData(ugrid(dent, [(42, cube[:1] + cube[2:] + tops)]))
w.SetFileName(str(out / "nonconvex_polyhedron.vtu"))
w.Write()


# -- higher-order cells: two cells sharing a face, nodes where VTK's parametric coordinates put them -----------
def pcoords(cls, n):
    cell = getattr(dm, cls)()
    cell.GetPointIds().SetNumberOfIds(n)
    cell.GetPoints().SetNumberOfPoints(n)
    if hasattr(cell, "SetUniformOrderFromNumPoints"):
        cell.SetUniformOrderFromNumPoints(n)
    cell.Initialize()
    pc = cell.GetParametricCoords()
    return np.array([pc[i] for i in range(3 * n)]).reshape(n, 3)


def place(family, pc, corners):
    """Node positions: the linear cell's interpolation of its corners at the nodes' parametric coordinates."""
    r, s, t = pc.T
    if family == "tet":
        w = np.stack([1 - r - s - t, r, s, t], 1)
    elif family == "wedge":
        w = np.concatenate([np.stack([1 - r - s, r, s], 1) * (1 - t)[:, None], np.stack([1 - r - s, r, s], 1)
                            * t[:, None]], 1)
    else:
        w = np.stack([(1 - r if x == 0 else r) * (1 - s if y == 0 else s) * (1 - t if z == 0 else t)
                      for x, y, z in HEX.astype(int)], 1)
    return w @ corners


PYRAMID_NODES = [(0,), (1,), (2,), (3,), (4,), (0, 1), (1, 2), (2, 3), (3, 0), (0, 4), (1, 4), (2, 4), (3, 4),
                 (0, 1, 2, 3), (0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4), "centroid"]


def pyramid_nodes(n, corners):
    out = []
    for node in PYRAMID_NODES[:n]:
        if node == "centroid":
            out.append(corners[:4].mean(0) * 0.75 + corners[4] * 0.25)
        else:
            out.append(corners[list(node)].mean(0))
    return np.array(out)


def bend(p):  # a smooth deformation: curved cells, straight data
    return p + 0.06 * np.stack([np.sin(np.pi * p[:, 1]), np.sin(np.pi * p[:, 2]), np.sin(np.pi * p[:, 0])], 1)


TET_PAIR = [np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float),
            np.array([[1, 1, 1], [0, 1, 0], [1, 0, 0], [0, 0, 1]], float)]
WEDGE_PAIR = [np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1]], float),
              np.array([[1, 1, 0], [0, 1, 0], [1, 0, 0], [1, 1, 1], [0, 1, 1], [1, 0, 1]], float)]
HEX_PAIR = [HEX, HEX + [1, 0, 0]]
PYR_PAIR = [np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1]]),
            np.array([[1, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [0.5, 0.5, 1]])]
HIGHER = [("tetra10", 24, "vtkQuadraticTetra", "tet", 10), ("hexahedron20", 25, "vtkQuadraticHexahedron", "hex", 20),
          ("hexahedron27", 29, "vtkTriQuadraticHexahedron", "hex", 27),
          ("hexahedron24", 33, "vtkBiQuadraticQuadraticHexahedron", "hex", 24),
          ("wedge15", 26, "vtkQuadraticWedge", "wedge", 15), ("wedge12", 31, "vtkQuadraticLinearWedge", "wedge", 12),
          ("wedge18", 32, "vtkBiQuadraticQuadraticWedge", "wedge", 18),
          ("pyramid13", 27, None, "pyramid", 13), ("pyramid19", 37, None, "pyramid", 19),
          ("lagrange_tetra20", 71, "vtkLagrangeTetra", "tet", 20),
          ("lagrange_hexahedron64", 72, "vtkLagrangeHexahedron", "hex", 64),
          ("lagrange_wedge18", 73, "vtkLagrangeWedge", "wedge", 18)]
for name, vtype, cls, family, n in HIGHER:
    pair = {"tet": TET_PAIR, "wedge": WEDGE_PAIR, "hex": HEX_PAIR, "pyramid": PYR_PAIR}[family]
    if family == "pyramid":
        nodes = [pyramid_nodes(n, c) for c in pair]
    else:
        pc = pcoords(cls, n)
        nodes = [place(family, pc, c) for c in pair]
    allp, rank = merge_points(np.vstack(nodes))
    cs = [(vtype, rank[:n]), (vtype, rank[n:])]
    allp, cs = shuffled(allp, cs, vtype)
    w = vtkXMLUnstructuredGridWriter()
    w.SetInputData(ugrid(bend(allp), cs, constant=False))
    w.SetFileName(str(out / f"{name}.vtu"))
    w.Write()

# -- a mesh with no point arrays, and one with cell data only ----------------------------------------------------
g = dm.vtkUnstructuredGrid()
vp = vtkPoints()
vp.SetData(numpy_to_vtk(HEX.copy(), deep=True))
g.SetPoints(vp)
g.InsertNextCell(12, 8, list(range(8)))
w = vtkXMLUnstructuredGridWriter()
w.SetInputData(g)
w.SetFileName(str(out / "no_arrays.vtu"))
w.Write()
a = numpy_to_vtk(np.array([7.0]), deep=True)
a.SetName("pressure")
g.GetCellData().AddArray(a)
w.SetFileName(str(out / "cell_data_only.vtu"))
w.Write()


# -- Exodus II: element blocks over one node table, three time steps -------------------------------------------
def write_exodus(path, pts, blocks):
    """blocks: [(connectivity in Exodus's node order, Exodus element type)]; nodal variables temperature and
    pressure at times 0, 0.5, 1."""
    import netCDF4

    times = [0.0, 0.5, 1.0]
    with netCDF4.Dataset(path, "w", format="NETCDF3_64BIT_OFFSET") as nc:
        nc.api_version = np.float32(8.1)
        nc.version = np.float32(8.1)
        nc.floating_point_word_size = np.int32(8)
        nc.file_size = np.int32(1)
        nc.title = "vfray corpus"
        dims = [("len_string", 33), ("len_name", 33), ("len_line", 81), ("four", 4), ("num_dim", 3),
                ("num_nodes", len(pts)), ("num_elem", sum(len(c) for c, _ in blocks)), ("num_el_blk", len(blocks))]
        for b, (conn, _) in enumerate(blocks, 1):
            dims += [(f"num_el_in_blk{b}", len(conn)), (f"num_nod_per_el{b}", conn.shape[1])]
        for dim, size in dims + [("num_nod_var", 2), ("time_step", None)]:
            nc.createDimension(dim, size)
        nc.createVariable("time_whole", "f8", ("time_step",))[:] = times
        nc.createVariable("eb_status", "i4", ("num_el_blk",))[:] = [1] * len(blocks)
        prop = nc.createVariable("eb_prop1", "i4", ("num_el_blk",))
        prop.setncattr("name", "ID")
        prop[:] = [10 * (b + 1) for b in range(len(blocks))]
        names = nc.createVariable("eb_names", "S1", ("num_el_blk", "len_name"))
        names[:] = netCDF4.stringtochar(np.array([etype.lower() + "s" for _, etype in blocks], "S33"))
        for axis, v in zip("xyz", pts.T):
            nc.createVariable(f"coord{axis}", "f8", ("num_nodes",))[:] = v
        cn = nc.createVariable("coor_names", "S1", ("num_dim", "len_name"))
        cn[:] = netCDF4.stringtochar(np.array(["X", "Y", "Z"], "S33"))
        for b, (conn, etype) in enumerate(blocks, 1):
            v = nc.createVariable(f"connect{b}", "i4", (f"num_el_in_blk{b}", f"num_nod_per_el{b}"))
            v.elem_type = etype
            v[:] = conn + 1
        nn = nc.createVariable("name_nod_var", "S1", ("num_nod_var", "len_name"))
        nn[:] = netCDF4.stringtochar(np.array(["temperature", "pressure"], "S33"))
        for var, f in ((1, lambda t: temperature(pts) * (1 + t)), (2, lambda t: pts[:, 2] + 10 * t)):
            v = nc.createVariable(f"vals_nod_var{var}", "f8", ("time_step", "num_nodes"))
            for s, t in enumerate(times):
                v[s] = f(t)


pts, rank = merge_points(np.vstack([HEX, HEX + [1, 0, 0]]))
second = rank[8:]
write_exodus(out / "blocks_steps.exo", pts, [(rank[:8][None], "HEX8"),
                                             (np.stack([second[[0, 1, 2, 4, 5, 6]], second[[0, 2, 3, 4, 6, 7]]]),
                                              "WEDGE")])
# quadratic hexahedra: Exodus numbers the vertical mid-edges (its nodes 12-15) before the top ones (16-19)
pc = pcoords("vtkQuadraticHexahedron", 20)
nodes = [place("hex", pc, c) for c in HEX_PAIR]
pts, rank = merge_points(np.vstack(nodes))
vtk_order = np.stack([rank[:20], rank[20:]])
exodus_order = np.empty_like(vtk_order)
exodus_order[:, [*range(12), 16, 17, 18, 19, 12, 13, 14, 15]] = vtk_order
write_exodus(out / "hex20_blocks.exo", bend(pts), [(exodus_order, "HEX20")])
total = sum(f.stat().st_size for f in out.iterdir())
print(f"scripts/make_reader_corpus: wrote {len(list(out.iterdir()))} files, {total / 1024:.0f} KiB, into {out}")
