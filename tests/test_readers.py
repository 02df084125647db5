"""Readers: the four real datasets' counts, .vts == PLOT3D, every format and encoding, and corrupt input."""

import base64
import importlib.metadata
import re
import zlib

import meshio
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vfray.errors import InputError, MeshError
from vfray.mesh import FACE_VERTS, load_tet_mesh, prepare
from vfray.readers import MeshData, load, meshio_reader, plot3d, vtk_reader, vts
from vfray.readers.base import reason

MODE = "omega3p.l0.m0000.1.3138186e+09.mod"

# README tables: points, tets, unique faces, boundary faces, zero-volume tets, scalar and its range.
DATASETS = {
    "blunt_fin": ("blunt_fin/bluntfinxyz.bin", {"q": "blunt_fin/bluntfinq.bin"}, 40_960, 187_395, 381_548, 13_516, 77,
                  "density", (0.1926, 4.9775)),
    "lox_post": ("lox_post/postxyz.bin", {"q": "lox_post/postq.bin"}, 109_744, 513_375, 1_040_588, 27_676, 0,
                 "velocity_magnitude", (0.0, 1.391)),
    "combustor": ("combustor/combxyz.bin", {"q": "combustor/combq.bin"}, 47_025, 215_040, 437_888, 15_616, 0,
                  "density", (0.1978, 0.7104)),
    "slac_pillbox": ("slac_pillbox/Pillbox3TenDSlice.ncdf", {"mode": "slac_pillbox/" + MODE}, 8_645, 31_135, 68_622,
                     12_704, 0, "efield_magnitude", (1.5e-11, 232.8)),
}  # fmt: skip


@pytest.fixture(scope="module")
def raw_meshes(data_dir):
    """Each dataset read once per module (LOX Post is the slow one)."""
    out = {}
    for name, (path, extra, *_rest) in DATASETS.items():
        out[name] = load(data_dir / path, **{k: data_dir / v for k, v in extra.items()})
    return out


@pytest.fixture(scope="module")
def tet_meshes(raw_meshes):
    return {name: prepare(raw_meshes[name], DATASETS[name][7]) for name in DATASETS}


def sorted_faces(tets):
    return np.sort(tets[:, FACE_VERTS].reshape(-1, 3).astype(np.int64), axis=1)


@pytest.mark.parametrize("name", list(DATASETS))
def test_dataset_counts_match_the_paper(tet_meshes, name):
    _, _, npts, ntets, nfaces, nboundary, ndegenerate, scalar, (lo, hi) = DATASETS[name]
    tm = tet_meshes[name]
    c = tm.counts
    assert (c["points"], c["tets"], c["faces"], c["boundary_faces"]) == (npts, ntets, nfaces, nboundary)
    assert tm.points.shape == (npts, 4) and tm.tets.shape == (ntets, 4) and len(tm.boundary) == nboundary
    assert c["degenerate"] == ndegenerate  # Blunt Fin's collapsed edge gives 77 (host/data/README.md pitfall 2): kept
    assert tm.scalar_name == scalar
    assert tm.scalar_range[0] == pytest.approx(lo, abs=1e-3 if lo > 1e-3 else 1e-11)
    assert tm.scalar_range[1] == pytest.approx(hi, rel=1e-4, abs=1e-3)


@pytest.mark.parametrize("name", list(DATASETS))
def test_dataset_orientation_and_adjacency(tet_meshes, name):
    tm = tet_meshes[name]
    p = tm.points[:, :3].astype(np.float64)
    a, b, c, d = (p[tm.tets[:, i]] for i in range(4))
    det = np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a))
    assert (det >= 0).all()
    hf = tm.nbr.ravel()
    inner = np.flatnonzero(hf >= 0)
    assert (hf[hf[inner]] == inner).all()  # nbr[nbr[t,i]] == t*4+i
    assert (hf[inner] // 4 != inner // 4).all()
    faces = sorted_faces(tm.tets)
    assert (faces[inner] == faces[hf[inner]]).all()  # paired half-faces are the same triangle
    # boundary = the triangles that occur exactly once, found independently of adjacency()
    key = (faces[:, 0] * len(tm.points) + faces[:, 1]) * len(tm.points) + faces[:, 2]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    once = np.flatnonzero(counts[inverse] == 1)
    assert np.array_equal(once, tm.boundary)
    assert tm.boundary.dtype == np.int32 and (np.diff(tm.boundary) > 0).all()


def test_device_layout(tet_meshes):
    tm = tet_meshes["blunt_fin"]
    assert tm.points.dtype == np.float32 and tm.points.flags.c_contiguous
    assert tm.tets.dtype == np.int32 and tm.nbr.dtype == np.int32 and tm.tets.flags.c_contiguous
    assert tm.bounds.shape == (2, 3)
    # README ranges: x [-7.816, 14.362], y [0, 8.328], z [0, 5.724]
    np.testing.assert_allclose(tm.bounds, [[-7.816, 0, 0], [14.362, 8.328, 5.724]], atol=1e-3)
    assert tm.counts["split"] == {"hexahedron": 37_479}
    assert tm.summary().startswith(tm.source)


def test_plot3d_values(raw_meshes):
    bf, lox, comb = raw_meshes["blunt_fin"], raw_meshes["lox_post"], raw_meshes["combustor"]
    assert bf.info["q_header"]["fsmach"] == pytest.approx(2.95)
    assert bf.info["q_header"]["time"] == pytest.approx(1.3911)
    assert bf.point_data["velocity_magnitude"].max() == pytest.approx(3.123, abs=1e-3)
    assert bf.point_data["stagnation_energy"].max() == pytest.approx(25.161, abs=1e-3)
    assert "iblank" not in bf.info
    assert lox.info["iblank"] == {1: 105_412, -1: 4_332}  # host/data/README.md pitfall 4
    assert (lox.point_data["density"] == 1.0).all()  # host/data/README.md pitfall 1
    assert (comb.point_data["stagnation_energy"] == 0).all()
    assert comb.point_data["density"].min() == pytest.approx(0.1978, abs=1e-4)


def test_slac_fields(raw_meshes, data_dir):
    slac = raw_meshes["slac_pillbox"]
    assert set(slac.point_data) >= {"efield_magnitude", "bfield_magnitude", "htmag"}
    assert slac.info["cells_in"] == {"tetrahedron_interior": 19_152, "tetrahedron_exterior": 11_983}
    bare = load(data_dir / "slac_pillbox/Pillbox3TenDSlice.ncdf")
    assert bare.point_data == {} and len(bare.tets) == 31_135
    with pytest.raises(MeshError, match="no point data"):
        prepare(bare)


def test_vts_equals_plot3d(raw_meshes, data_dir):
    vts = load(data_dir / "blunt_fin/bluntfin.vts")
    bf = raw_meshes["blunt_fin"]
    assert vts.info["dims"] == (40, 32, 32) == bf.info["dims"]
    assert np.array_equal(vts.points, bf.points)
    assert np.array_equal(vts.point_data["Density"], bf.point_data["density"])
    assert np.array_equal(vts.point_data["StagnationEnergy"], bf.point_data["stagnation_energy"])
    assert np.array_equal(vts.tets, bf.tets)
    assert prepare(vts).scalar_name == "Density"  # the default finds density whatever its case


def test_lox_seam_weld(raw_meshes):
    # host/data/README.md pitfall 3: j=0 and j=75 coincide (1,444 points); the odd cell count means the checkerboard
    # diagonals disagree across the welded seam, so its triangles stay unpaired boundary faces.
    tm = prepare(raw_meshes["lox_post"], "velocity_magnitude", weld=1e-6)
    assert tm.counts["welded"] == 1_444 and tm.counts["points"] == 108_300
    assert tm.counts["boundary_faces"] == 27_676 and tm.counts["dropped_collapsed"] == 0


def test_plot3d_grid_only_and_load_tet_mesh(data_dir):
    grid = load(data_dir / "combustor/combxyz.bin")
    assert grid.point_data == {} and len(grid.tets) == 215_040
    tm = load_tet_mesh(data_dir / "combustor/combxyz.bin", q=data_dir / "combustor/combq.bin", scalar="DENSITY")
    assert tm.scalar_name == "density"


# ---------------------------------------------------------------------------------------------
# meshio cell types that are not split, and the HAVS .off reader


def test_tetra_and_higher_order_cells(tmp_path):
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0], [1, 1, 1]])
    mids = (pts[[0, 1, 2, 0, 1, 2]] + pts[[1, 2, 0, 3, 3, 3]]) / 2  # tetra10 edge nodes, VTK order
    allpts = np.vstack([pts, mids])
    cells = [("tetra", np.array([[1, 2, 3, 4]])), ("tetra10", np.array([[0, 1, 2, 3, *range(5, 11)]]))]
    path = tmp_path / "quadratic.vtu"
    meshio.write_points_cells(path, allpts, cells, point_data={"s": allpts[:, 0]})
    raw = load(path)
    assert raw.info["linearised"] == {"tetra10": 1}
    tm = prepare(raw)
    assert raw.info["subdivided_tets"] == 8 and tm.counts["tets"] == 9  # the tetra10 into 8, through its edge nodes
    assert tm.counts["unused_points"] == 0  # every edge node's value is rendered


def test_meshio_private_reader_table_is_where_we_use_it():
    """readers/meshio_reader.py calls meshio's private reader table (meshio.read() exits the process on
    failure); setup.cfg pins meshio below 5.4 for it. If a meshio release moves or reshapes the table,
    this fails, naming it, instead of every meshio file failing as "cannot read"."""
    from vfray.readers import meshio_reader

    table = meshio_reader._reader_table()
    assert isinstance(table, dict), f"meshio._helpers.reader_map is a {type(table).__name__}, not a dict"
    for ext, filetypes in meshio_reader.extensions().items():
        if ext in (".vtu", ".vtk", ".msh", ".xdmf"):
            for ft in filetypes:
                assert callable(table.get(ft)), f"meshio reader_map has no reader for {ft!r} ({ext})"
    from meshio._vtk_common import meshio_to_vtk_type  # readers/meshio_reader.py: cell names to VTK type ids
    assert meshio_to_vtk_type["tetra10"] == 24 and meshio_to_vtk_type["hexahedron27"] == 29
    spec = importlib.metadata.requires("vfray")
    bound = [r for r in spec if r.replace(" ", "").startswith("meshio")]
    assert bound and "<" in bound[0], f"setup.cfg must bound meshio from above (private reader_map): {bound}"
    major_minor = tuple(int(x) for x in meshio.__version__.split(".")[:2])
    assert major_minor < (5, 4), f"meshio {meshio.__version__} is past the bound the reader was checked against"


def test_unsupported_cells(tmp_path):
    from vfray.readers import meshio_reader

    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    path = tmp_path / "poly.vtu"
    meshio.write_points_cells(path, pts, [("polyhedron4", [[[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]])])
    assert len(load(path).tets) == 1  # VTK reads meshio's polyhedron; a tet is convex: one tet
    with pytest.raises(MeshError, match=r"polyhedron4 cells: .*install vfray\[vtk\].*poly\.vtu"):
        meshio_reader.read(str(path), ".vtu")
    path = tmp_path / "polygons.vtu"
    meshio.write_points_cells(path, pts, [("polygon", [[0, 1, 2, 3]]), ("triangle", [[0, 1, 3]])])
    with pytest.raises(MeshError, match=r"a surface-only mesh .*polygon: 1.*polygons\.vtu"):
        load(path)


def test_havs_off(tmp_path):
    path = tmp_path / "two.off"
    path.write_text("5 2\n0 0 0 0.5\n1 0 0 1\n0 1 0 2\n0 0 1 3\n1 1 1 4\n0 1 2 3\n1 2 3 4\n")
    tm = load_tet_mesh(path)
    assert tm.counts["tets"] == 2 and tm.scalar_name == "scalar" and tm.scalar_range == (0.5, 4.0)
    path.write_text("5 9\n0 0 0 0.5\n")
    with pytest.raises(InputError, match="truncated"):
        load(path)


# ---------------------------------------------------------------------------------------------
# small synthetic files in every encoding


def small_grid(ni=3, nj=4, nk=2, seed=0):
    rng = np.random.default_rng(seed)
    n = ni * nj * nk
    i, j, k = np.unravel_index(np.arange(n), (nk, nj, ni))[::-1]
    xyz = np.stack([i, j, k], 1) + 0.1 * rng.random((n, 3))
    q = rng.random((5, n)) + [[1], [0], [0], [0], [0]]
    return (ni, nj, nk), xyz.astype(np.float32), q.astype(np.float32)


def write_plot3d(tmp_path, dims, xyz, q=None, iblank=None, order=">", qpad=0):
    grid = tmp_path / "g.xyz"
    parts = [np.array(dims, f"{order}i4").tobytes(), xyz.T.astype(f"{order}f4").tobytes()]
    if iblank is not None:
        parts.append(np.asarray(iblank, f"{order}i4").tobytes())
    grid.write_bytes(b"".join(parts))
    if q is None:
        return grid, None
    qfile = tmp_path / "g.q"
    head = np.array(dims, f"{order}i4").tobytes() + np.array([0.5, 0, 1e6, 2], f"{order}f4").tobytes()
    qfile.write_bytes(head + q.astype(f"{order}f4").tobytes() + bytes(qpad))
    return grid, qfile


def vts_bytes(dims, arrays, mode="zlib", block=64, header="UInt32"):
    """A .vts in one of: zlib (VTK style, base64 appended), zlib-inline, raw, raw-zlib, binary, ascii."""
    hdt = "<u4" if header == "UInt32" else "<u8"

    def encode(arr):
        data = arr.astype(arr.dtype.newbyteorder("<")).tobytes()
        if "zlib" in mode:
            chunks = [data[i : i + block] for i in range(0, len(data), block)]
            comp = [zlib.compress(c) for c in chunks]
            last = len(chunks[-1]) if len(chunks[-1]) != block else 0
            head = np.array([len(chunks), block, last, *map(len, comp)], hdt).tobytes()
            if mode == "raw-zlib":
                return head + b"".join(comp)
            return base64.b64encode(head) + base64.b64encode(b"".join(comp))
        head = np.array([len(data)], hdt).tobytes()
        return head + data if mode == "raw" else base64.b64encode(head + data)

    ext = f"0 {dims[0] - 1} 0 {dims[1] - 1} 0 {dims[2] - 1}"
    appended, xml = b"", []
    for name, arr in arrays.items():
        ncomp = arr.shape[1] if arr.ndim == 2 else 1
        attrs = f'type="Float32" NumberOfComponents="{ncomp}"' + (f' Name="{name}"' if name != "Points" else "")
        if mode == "ascii":
            body, fmt = " ".join(map(repr, arr.ravel().tolist())), 'format="ascii"'
        elif mode in ("binary", "zlib-inline"):
            body, fmt = encode(arr).decode(), 'format="binary"'
        else:
            body, fmt = "", f'format="appended" offset="{len(appended)}"'
            appended += encode(arr)
        xml.append((name, f"<DataArray {attrs} {fmt}>{body}</DataArray>"))
    comp = ' compressor="vtkZLibDataCompressor"' if "zlib" in mode else ""
    pd = "".join(x for n, x in xml if n != "Points")
    pts = "".join(x for n, x in xml if n == "Points")
    text = (
        f'<?xml version="1.0"?>\n<VTKFile type="StructuredGrid" version="1.0" byte_order="LittleEndian" '
        f'header_type="{header}"{comp}>\n<StructuredGrid WholeExtent="{ext}"><Piece Extent="{ext}">'
        f"<PointData>{pd}</PointData><Points>{pts}</Points></Piece></StructuredGrid>\n"
    ).encode()
    if appended:
        enc = "raw" if mode.startswith("raw") else "base64"
        text += f'<AppendedData encoding="{enc}">\n_'.encode() + appended + b"\n</AppendedData>\n"
    return text + b"</VTKFile>\n"


@pytest.mark.parametrize("mode", ["zlib", "zlib-inline", "raw", "raw-zlib", "binary", "ascii"])
@pytest.mark.parametrize("header", ["UInt32", "UInt64"])
def test_vts_encodings(tmp_path, mode, header):
    dims, xyz, q = small_grid()
    mom = q[1:4].T.copy()
    path = tmp_path / "g.vts"
    for block in (64, 7, 32, 10_000):  # blocks with a partial last one, exact multiples (32), one block
        path.write_bytes(vts_bytes(dims, {"Density": q[0], "Momentum": mom, "Points": xyz}, mode, block, header))
        m = load(path)
        assert np.array_equal(m.points, xyz.astype(np.float64))
        assert np.array_equal(m.point_data["Density"], q[0].astype(np.float64))
        np.testing.assert_allclose(m.point_data["Momentum_magnitude"], np.linalg.norm(mom.astype(float), axis=1))
        assert m.tets.shape == (5 * 2 * 3 * 1, 4)


def test_plot3d_variants(tmp_path):
    dims, xyz, q = small_grid()
    n = len(xyz)
    grid, qf = write_plot3d(tmp_path, dims, xyz, q, qpad=484)  # bluntfinq.bin-style padding
    m = load(grid, q=qf)
    assert np.array_equal(m.points, xyz.astype(np.float64)) and np.array_equal(m.point_data["density"], q[0])
    np.testing.assert_allclose(m.point_data["velocity_magnitude"], np.linalg.norm(q[1:4], axis=0) / q[0], rtol=1e-6)
    grid, qf = write_plot3d(tmp_path, dims, xyz, q, iblank=np.where(np.arange(n) % 3, 1, -1))
    assert load(grid, q=qf).info["iblank"] == {-1: 8, 1: 16}
    grid, qf = write_plot3d(tmp_path, dims, xyz, q, order="<")
    m2 = load(grid, q=qf)
    assert m2.info["byte_order"] == "little" and np.array_equal(m2.points, m.points)
    grid.write_bytes(grid.read_bytes() + bytes(100))  # NAS-style block padding after the grid
    assert load(grid).info["trailing_bytes"] == 100


# ---------------------------------------------------------------------------------------------
# errors: missing, unknown, mismatched, garbage, truncated, corrupted


def test_missing_and_unknown(tmp_path, data_dir):
    with pytest.raises(InputError, match=r"file not found \(.*nope\.vtu\)"):
        load(tmp_path / "nope.vtu")
    with pytest.raises(InputError, match="is a directory"):
        load(tmp_path)
    odd = tmp_path / "mesh.foo"
    odd.write_text("hello")
    with pytest.raises(InputError, match=r"unknown mesh format '\.foo'.*plot3d.*\.vts.*\.vtu.*mesh\.foo") as err:
        load(odd)
    assert "\n" not in str(err.value)
    with pytest.raises(InputError, match=r"file not found \(.*nope\.q\)"):
        load(data_dir / "blunt_fin/bluntfinxyz.bin", q=tmp_path / "nope.q")
    with pytest.raises(InputError, match=r"q= is for PLOT3D grids .*bluntfin\.vts"):
        load(data_dir / "blunt_fin/bluntfin.vts", q=data_dir / "blunt_fin/bluntfinq.bin")
    with pytest.raises(InputError, match="mode= is for SLAC"):
        load(data_dir / "blunt_fin/bluntfin.vts", mode=data_dir / "slac_pillbox" / MODE)


def test_q_dims_differ_from_grid(data_dir):
    with pytest.raises(InputError,
                       match=r"q file dims \(57, 33, 25\) differ from the grid's \(40, 32, 32\).*combq\.bin"):
        load(data_dir / "blunt_fin/bluntfinxyz.bin", q=data_dir / "combustor/combq.bin")


def test_netcdf_errors(tmp_path, data_dir):
    import scipy.io

    mesh = data_dir / "slac_pillbox/Pillbox3TenDSlice.ncdf"
    bad_mode = tmp_path / "short.mod"
    with scipy.io.netcdf_file(bad_mode, "w") as f:
        f.createDimension("ncoord", 10)
        f.createDimension("xyz", 3)
        f.createVariable("efield", "d", ("ncoord", "xyz"))[:] = 1.0
    with pytest.raises(InputError, match=r"no per-vertex field for the mesh's 8645 vertices.*short\.mod"):
        load(mesh, mode=bad_mode)
    with pytest.raises(InputError, match=r"no coords.*not a SLAC mesh.*short\.ncdf"):
        load(bad_mode.rename(tmp_path / "short.ncdf"))
    h5 = tmp_path / "v4.nc"
    h5.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))
    with pytest.raises(InputError, match="NetCDF-4/HDF5"):
        load(h5)


# What each reader says about random bytes: vfray's decoders what is wrong, VTK and meshio their own reason.
RANDOM_BYTES = {
    ".bin": r"PLOT3D grid dimensions (ni nj nk \(int32 at byte 0\) are \(-?\d+, -?\d+, -?\d+\), not positive|"
            r"\(\d+, \d+, \d+\) \([\d,]+ points\) need [\d,]+ \(dims, X Y Z float32\) or [\d,]+ .* "
            r"the file has [\d,]+)",
    ".vts": r"not a VTK XML \.vts file \(VTK's vtkXMLStructuredGridReader refuses it\)",
    ".ncdf": r"mesh is not a NetCDF-3 file \(bad magic b'.+'\)",
    ".vtu": r"not a VTK XML \.vtu file \(VTK's vtkXMLUnstructuredGridReader refuses it\)",
    ".vtk": r"VTK cannot read the file: Unrecognized file type",
    ".off": r"cannot read as off \(off: UnicodeDecodeError: 'utf-8' codec can't decode",
    ".msh": r"cannot read as ansys/gmsh \(ansys: UnicodeDecodeError: .*; gmsh: UnicodeDecodeError",
}


@pytest.mark.parametrize("ext", list(RANDOM_BYTES))
@pytest.mark.parametrize("seed", range(3))
def test_random_bytes(tmp_path, ext, seed):
    rng = np.random.default_rng(seed)
    path = tmp_path / f"junk{ext}"
    path.write_bytes(rng.integers(0, 256, int(rng.integers(0, 5000)), dtype=np.uint8).tobytes())
    with pytest.raises(InputError, match=RANDOM_BYTES[ext]) as err:
        load(path)
    assert str(err.value).endswith(f"({path})") and "\n" not in str(err.value)


TINY = {
    ".bin": r"PLOT3D grid (file is too short \([0-8] bytes\) to hold its dimensions \(ni nj nk: 3 int32 at byte 0, "
            r"12 bytes\)|dimensions ni nj nk \(int32 at byte 0\) are \(0, 0, 0\), not positive)",
    ".vts": RANDOM_BYTES[".vts"],
    ".ncdf": r"mesh is not a NetCDF-3 file \(bad magic b'.*'\)|corrupt NetCDF mesh: scipy's NetCDF reader refuses it "
             r"\(IndexError: index 0 is out of bounds",
    ".vtu": RANDOM_BYTES[".vtu"],
}


def test_empty_and_tiny_files(tmp_path):
    for ext in (".bin", ".vts", ".ncdf", ".vtu"):
        for content in (b"", b"\x00", b"CDF\x01", b"<VTKFile", bytes(12)):
            path = tmp_path / f"tiny{ext}"
            path.write_bytes(content)
            with pytest.raises(InputError, match=TINY[ext]):
                load(path)


def test_truncated_plot3d(tmp_path, data_dir):
    for name in ("bluntfinxyz.bin", "bluntfinq.bin"):
        raw = (data_dir / "blunt_fin" / name).read_bytes()
        for cut in (0, 5, 11, 12, 27, 28, 4000, len(raw) // 2, len(raw) - 485 - 4):
            path = tmp_path / ("cut.bin" if name.endswith("xyz.bin") else "cut.q")
            path.write_bytes(raw[:cut])
            with pytest.raises(InputError, match=r"PLOT3D .*(too short|need|not positive)"):
                if name.endswith("xyz.bin"):
                    load(path)
                else:
                    load(data_dir / "blunt_fin/bluntfinxyz.bin", q=path)


def test_truncated_vts(tmp_path, data_dir):
    raw = (data_dir / "blunt_fin/bluntfin.vts").read_bytes()
    path = tmp_path / "cut.vts"
    for cut in (10, 500, 1000, 2000, len(raw) // 3, len(raw) - 200):
        path.write_bytes(raw[:cut])
        with pytest.raises(InputError, match=r"VTK cannot read the file: |not a VTK XML \.vts file"):
            load(path)
        with pytest.raises(InputError, match=VTS_KINDS):  # vfray's own decoder, for installs without VTK
            vts.read(str(path))
    # Without "</AppendedData></VTKFile>" every byte of data is still there: VTK reads it all, vfray's
    # decoder refuses; neither may return anything else.
    path.write_bytes(raw[:-17])
    with pytest.raises(InputError, match="truncated"):
        vts.read(str(path))
    if vtk_reader.available():
        whole = load(data_dir / "blunt_fin/bluntfin.vts")
        cut = load(path)
        assert np.array_equal(cut.points, whole.points) and np.array_equal(cut.tets, whole.tets)
        assert all(np.array_equal(cut.point_data[k], v) for k, v in whole.point_data.items())


def test_huge_dims_are_refused_before_reading(tmp_path):
    path = tmp_path / "huge.bin"
    path.write_bytes(np.array([100_000, 100_000, 100_000], ">i4").tobytes() + bytes(1000))
    with pytest.raises(InputError, match="need"):
        load(path)
    dims, xyz, q = small_grid()
    text = vts_bytes(dims, {"Density": q[0], "Points": xyz}).replace(b'"0 2 0 3 0 1"', b'"0 99999 0 99999 0 99"')
    path = tmp_path / "huge.vts"
    path.write_bytes(text)
    with pytest.raises(InputError, match="cannot fit"):
        load(path)


FUZZ = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def corruptions(size):
    """Byte edits (position, value) plus an optional cut length."""
    return st.tuples(
        st.lists(st.tuples(st.integers(0, size - 1), st.integers(0, 255)), min_size=1, max_size=8),
        st.one_of(st.none(), st.integers(0, size)),
    )


def corrupt(data, edits):
    changes, cut = edits
    b = bytearray(data)
    for pos, val in changes:
        b[pos] = val
    return bytes(b if cut is None else b[:cut])


# The messages of vfray's own decoders: each names the field, byte offset or counts that are wrong. The fuzz
# tests accept only these from them: anything else (an IndexError, say) is a bug in the decoder.
PLOT3D_KINDS = (r"^PLOT3D (grid|solution \(q\)) (file is too short \(\d+ bytes\) to hold its dimensions \(ni nj nk: "
                r"3 int32 at byte 0|dimensions ni nj nk \(int32 at byte 0\) are \(.*\), not positive|dimensions "
                r"\(\d+, \d+, \d+\) \([\d,]+ points\) need [\d,]+ \(dims, .*\) bytes but the file has [\d,]+ )"
                r"|^q file dims \(\d+, \d+, \d+\) differ from the grid's \(\d+, \d+, \d+\)")
VTS_KINDS = (r"^(array '[^']*': (truncated block header: \d+ UInt(32|64) values need \d+ bytes, \d+ present|"
             r"corrupt compression header \([\d,]+ blocks for [\d,]+ bytes, [\d,]+ bytes of data present\)|"
             r"compressed blocks hold [\d,]+ bytes \(|compressed data truncated \(\d+ of \d+ bytes\)|"
             r"block \d+ \(compressed bytes [\d,]+ to [\d,]+\) does not decompress \((zlib|lzma): |"
             r"block \d+ decompresses to \d+ bytes, expected \d+|header says \d+ bytes, expected \d+ \(\d+ present\)|"
             r"bad base64 data \(|\d+ ascii values, expected \d+|bad ascii value \(|unsupported type |"
             r"NumberOfComponents=|offset [\d,]+ outside the appended data \([\d,]+ bytes\)|unknown format )|"
             r"appended data is truncated \(no '_' marker or no </AppendedData>\)|malformed <AppendedData> tag|"
             r"not a VTK XML file \(|not a VTK StructuredGrid file \(root <|\.vts files with \d+ pieces|"
             r"bad Extent '.*': expected 6 integers|Extent '.*' (gives non-positive dims|\([\d,]+ points\) cannot fit)|"
             r"unknown (byte_order|header_type|AppendedData encoding) |unsupported compressor |"
             r"<\w+> (has no \w+|\w+='.*' is not an integer)|no <Points> array|Points have \d+ components, expected 3|"
             r"arrays refer to appended data but there is no <AppendedData>)")


def _loads_or_input_error(path, kinds, read=load, **kw):
    """read(path), then prepare; READ (load, or a decoder's own read) may refuse the file only with one of
    KINDS (a regex of the decoder's messages), prepare with a MeshError (NaN, non-manifold... from corrupted
    numbers)."""
    try:
        mesh = read(str(path), **kw)
    except InputError as exc:
        what = exc.what
        assert re.search(kinds, what), f"not one of the decoder's own messages: {what}"
        assert "\n" not in str(exc) and exc.where in (str(path), str(kw.get("q")))
        return "refused"
    try:
        prepare(mesh)
    except MeshError:
        return "refused by prepare"
    return "loaded"


_DIMS, _XYZ, _Q = small_grid()
_GRID_BYTES = np.array(_DIMS, ">i4").tobytes() + _XYZ.T.astype(">f4").tobytes()
_Q_BYTES = np.array(_DIMS, ">i4").tobytes() + bytes(16) + _Q.astype(">f4").tobytes()
_VTS_BYTES = vts_bytes(_DIMS, {"Density": _Q[0], "Momentum": _Q[1:4].T.copy(), "Points": _XYZ}, "zlib", 64)


@FUZZ
@given(edits=corruptions(len(_GRID_BYTES)), qedits=corruptions(len(_Q_BYTES)))
def test_fuzz_plot3d(tmp_path, edits, qedits):
    grid, q = tmp_path / "f.bin", tmp_path / "f.q"
    grid.write_bytes(corrupt(_GRID_BYTES, edits))
    q.write_bytes(corrupt(_Q_BYTES, qedits))
    _loads_or_input_error(grid, PLOT3D_KINDS, q=q)


@FUZZ
@given(edits=corruptions(len(_VTS_BYTES)))
def test_fuzz_vts(tmp_path, edits):
    path = tmp_path / "f.vts"
    path.write_bytes(corrupt(_VTS_BYTES, edits))
    _loads_or_input_error(path, VTS_KINDS, read=vts.read)  # load() reads .vts with VTK where it is installed


def test_corrupt_netcdf_header(tmp_path, data_dir):
    raw = (data_dir / "slac_pillbox/Pillbox3TenDSlice.ncdf").read_bytes()
    rng = np.random.default_rng(7)
    path = tmp_path / "c.ncdf"
    refused_by_scipy = 0
    for _ in range(30):
        b = bytearray(raw[:4096] if rng.random() < 0.3 else raw)
        for pos in rng.integers(4, 600, 4):  # the header: dims, variable shapes and offsets
            b[pos] = int(rng.integers(0, 256))
        path.write_bytes(bytes(b))
        try:
            load(path)
        except InputError as exc:
            assert re.search(SLAC_KINDS, exc.what), f"not one of the SLAC reader's messages: {exc.what}"
            if exc.__cause__ is not None:  # scipy's refusal: its own reason is in the line
                assert reason(exc.__cause__) in exc.what
                refused_by_scipy += 1
    assert refused_by_scipy > 0


SLAC_KINDS = (r"^(corrupt NetCDF mesh: scipy's NetCDF reader refuses it \(\w+(: .+)?\)|mesh is not a NetCDF-3 file|"
              r"no coords\(ncoords, 3\) variable \(it has .*\)|coords has shape \(.*\) \(\w+\), expected|"
              r"no tetrahedron_interior or tetrahedron_exterior table|tetrahedron_\w+ has shape \(.*\) \(\w+\), "
              r"expected \(k, >=5\) integers)")


def test_decoder_messages_name_what_is_wrong(tmp_path):
    """vfray's own decoders say which field, offset or count is wrong."""
    grid, _ = write_plot3d(tmp_path, _DIMS, _XYZ)
    raw = grid.read_bytes()
    grid.write_bytes(raw[:5])
    with pytest.raises(InputError, match=r"too short \(5 bytes\) to hold its dimensions \(ni nj nk: 3 int32 at byte 0"):
        load(grid)
    grid.write_bytes(np.array([3, -4, 2], ">i4").tobytes() + raw[12:])
    with pytest.raises(InputError, match=r"dimensions ni nj nk \(int32 at byte 0\) are \(3, -4, 2\), not positive"):
        load(grid)
    grid.write_bytes(raw[:-1])
    with pytest.raises(InputError, match=r"dimensions \(3, 4, 2\) \(24 points\) need 300 \(dims, X Y Z float32\) or "
                                         r"396 \(dims, X Y Z float32, IBLANK int32\) bytes but the file has 299 "):
        load(grid)
    dims, xyz, q = small_grid()
    path = tmp_path / "f.vts"
    text = vts_bytes(dims, {"Density": q[0], "Points": xyz}, "ascii")
    path.write_bytes(text.replace(b"</DataArray>", b" 7</DataArray>", 1))
    with pytest.raises(InputError, match=r"array 'Density': 25 ascii values, expected 24"):
        vts.read(str(path))
    text = vts_bytes(dims, {"Density": q[0], "Points": xyz}, "raw-zlib")
    data = text.index(b"_", text.index(b">", text.index(b"<AppendedData"))) + 1
    at = data + 4 * (3 + int(np.frombuffer(text, "<u4", 1, data)[0]))  # past Density's block header
    path.write_bytes(text[:at] + b"\xff\xff" + text[at + 2:])
    with pytest.raises(InputError, match=r"array 'Density': block 0 \(compressed bytes 0 to \d+\) does not "
                                         r"decompress \(zlib: Error -3 while decompressing data"):
        vts.read(str(path))
    off = tmp_path / "bad.off"
    off.write_text("5 2\n0 0 0 0.5\n1 0 0 1\n0 1 0 2\n0 0 1 3\n1 1 1 4\n0 1 2 3\n1 2 x 4\n")
    with pytest.raises(InputError, match=r"tet \(v0 v1 v2 v3\) table: row 1 has a bad number 'x' \(value 29 of"):
        load(off)


def test_library_reasons_and_decoder_bugs(tmp_path, monkeypatch, data_dir):
    """A library reader's exception is one line with the library's reason; an unforeseen exception from
    vfray's own decoders is not dressed up as a corrupt file: it is a bug, and reaches the caller as it is."""
    path = tmp_path / "m.vtu"
    meshio.write_points_cells(path, np.eye(4, 3), [("tetra", [[0, 1, 2, 3]])])

    def broken(*args, **kwargs):
        raise KeyError("boom")

    monkeypatch.setattr(vtk_reader, "available", lambda: False)
    monkeypatch.setattr(meshio_reader, "convert", broken)
    with pytest.raises(InputError, match=r"^meshio failed to read it \(KeyError: 'boom'\); the file may be corrupt "
                                         r"\(VFRAY_DEBUG=1 shows the traceback\) \(.*m\.vtu\)$"):
        load(path)
    monkeypatch.setattr(plot3d, "structured_mesh", broken)
    with pytest.raises(KeyError, match="boom"):
        load(data_dir / "blunt_fin/bluntfinxyz.bin")


def test_mesh_dataclass_from_loader(raw_meshes):
    m = raw_meshes["combustor"]
    assert isinstance(m, MeshData) and m.points.dtype == np.float64 and m.tets.dtype == np.int64
    assert m.info["format"] == "plot3d" and m.source.endswith("combxyz.bin")


@pytest.mark.parametrize("reader", ["meshio", "vtk"])
def test_vector_components(tmp_path, reader):
    """A vector array renders by its magnitude (NAME or NAME_magnitude) or by one component (NAME:K, K from 0
    or x/y/z), point and cell data alike, read by either reader; a component out of range is one line."""
    from vfray.readers import choose_scalar, meshio_reader, vtk_reader
    from vfray.readers.base import choose_cell_scalar

    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [2, 0, 1]], float)
    hexless = np.array([[0, 1, 2, 3], [1, 2, 3, 4], [1, 3, 4, 5]])
    vel = np.stack([pts[:, 0] + 1, 2 * pts[:, 1], 3 * pts[:, 2] - pts[:, 0]], 1)
    flux = np.array([[1.0, 2.0], [3.0, -4.0], [0.5, 7.0]])
    path = tmp_path / "v.vtu"
    meshio.write(path, meshio.Mesh(pts, [("tetra", hexless)], point_data={"velocity": vel},
                                   cell_data={"flux": [flux]}))
    raw = (meshio_reader.read if reader == "meshio" else vtk_reader.read)(str(path), ".vtu")
    for spec, want in [("velocity:1", vel[:, 1]), ("VELOCITY:z", vel[:, 2]), ("velocity:0", vel[:, 0]),
                       ("velocity", np.linalg.norm(vel, axis=1)), ("velocity:magnitude", np.linalg.norm(vel, axis=1))]:
        assert choose_cell_scalar(raw, spec) is None
        name, values = choose_scalar(raw, spec, raw.tets)
        np.testing.assert_allclose(values, want, rtol=1e-15, err_msg=spec)
    assert choose_scalar(raw, "velocity:z", raw.tets)[0] == "velocity:2"
    for spec, want in [("flux:1", flux[:, 1]), ("flux", np.linalg.norm(flux, axis=1))]:
        name = choose_cell_scalar(raw, spec)
        np.testing.assert_allclose(raw.cell_data[name], want[raw.tet_cell], rtol=1e-15, err_msg=spec)
    with pytest.raises(MeshError, match=r"'velocity:3': vector 'velocity' has 3 components: NAME:K takes K in 0\.\.2"):
        choose_scalar(raw, "velocity:3", raw.tets)
    with pytest.raises(MeshError, match=r"unknown scalar 'speed'; available: .*velocity:0\.\.2"):
        choose_scalar(raw, "speed", raw.tets)
