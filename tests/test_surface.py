"""The boundary and wall surfaces (vfray.walls): winding, closure and volume on grids whose answer is known, the
no-slip walls of the PLOT3D datasets, `vfray surface` end to end and the boundary line of `vfray info`."""

import dataclasses
import json

import meshio
import numpy as np
import pytest
import trimesh

import meshgen
from vfray import api, datasets, walls
from vfray.cli import main
from vfray.errors import MeshError, OutputError, UsageError
from vfray.mesh import from_arrays
from vfray.readers import MeshData as RawMesh

# The no-slip wall faces of the PLOT3D datasets, measured (about 4.8K, 11.1K and 4.9K expected): the fin with
# its plate, the post with its base, the combustor's walls. Their speed is exactly 0 there, so 0 and 1e-3 of the
# largest speed find the same faces on Blunt Fin, 0 to 1e-6 on all three.
WALL_FACES = {"blunt_fin": 4837, "lox_post": 11101, "combustor": 4988}


def _tm(points, tets):
    return from_arrays(points, tets, points[:, 0])


def _normals_point_away(vertices, triangles, inside):
    """Each triangle's normal points away from INSIDE (a point of the convex solid)."""
    p = vertices[triangles]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return np.einsum("ij,ij->i", n, p.mean(axis=1) - inside) > 0


@pytest.mark.parametrize("n", [1, 2, 4])
def test_unit_cube_boundary_is_closed_outward_and_encloses_one(n):
    """A Kuhn grid of the unit cube: 2 triangles per boundary square (12 n^2), the (n+1)^3 - (n-1)^3 points of the
    box's surface, wound outward, closed, consistently, enclosing 1 (the tets' sum) to 1e-12."""
    pts, tets = meshgen.grid_mesh(n, n, n)
    tm = _tm(pts, tets)
    v, t = walls.boundary(tm)
    assert t.shape == (12 * n * n, 3) and t.dtype == np.int64 and v.dtype == np.float64
    assert len(v) == (n + 1) ** 3 - (n - 1) ** 3 and np.array_equal(np.unique(t), np.arange(len(v)))
    assert _normals_point_away(v, t, np.full(3, 0.5)).all()
    assert np.isin(v, (0.0, 1.0)).any(axis=1).all()   # only points of the box's faces
    c = walls.check(tm)
    assert c["closed"] and c["consistent"] and c["open_edges"] == c["nonmanifold_edges"] == c["misoriented_edges"] == 0
    assert abs(c["volume"] - 1) < 1e-12 and abs(c["tets_volume"] - 1) < 1e-12 and c["rel_diff"] < 1e-12
    assert c["edges"] == 3 * c["faces"] // 2   # a closed triangle surface: each edge on two of them


def test_boundary_is_in_world_coordinates_far_from_the_origin():
    """Vertices are the float64 positions as read, not the device's centred (float32) ones."""
    pts, tets = meshgen.grid_mesh(2, 2, 2, lo=(1e4, -3.0, 7.0), hi=(1e4 + 0.5, -2.0, 7.25))
    v, t = walls.boundary(_tm(pts, tets))
    assert np.array_equal(np.unique(v[:, 0]), np.array([1e4, 1e4 + 0.25, 1e4 + 0.5]))
    c = walls.check(_tm(pts, tets))
    assert c["closed"] and c["consistent"] and abs(c["volume"] - 0.125) < 1e-12


@pytest.mark.parametrize("keep, volume", [
    (~np.pad(np.ones((1, 1, 2), bool), ((1, 1), (1, 1), (0, 0))), 8 / 9),    # a through-hole along z
    (~np.pad(np.ones((1, 1, 1), bool), 1), 26 / 27),                        # a closed cavity inside
    (meshgen.u_shape_cells(3, 2), 7 / 9),                                    # a non-convex U
])
def test_holes_and_cavities_keep_the_boundary_closed(keep, volume):
    """Non-convex meshes: the boundary, the hole's or cavity's walls included, is closed and wound consistently,
    and the divergence theorem gives the tets' volume (a cavity's faces wind into it: out of the mesh)."""
    pts, tets = meshgen.grid_cells_mesh(keep)
    c = walls.check(_tm(pts, tets))
    assert c["closed"] and c["consistent"]
    assert abs(c["volume"] - volume) < 1e-12 and abs(c["tets_volume"] - volume) < 1e-12


def test_cubes_meeting_at_an_edge_are_not_closed():
    """Two cubes that share only an edge: that edge is on four boundary faces (no 2-manifold), still wound each
    way as often, and the volume is still the tets'."""
    pts, tets = meshgen.grid_cells_mesh(np.array([[[True], [False]], [[False], [True]]]))
    c = walls.check(_tm(pts, tets))
    assert not c["closed"] and c["nonmanifold_edges"] == 1 and c["open_edges"] == 0 and c["consistent"]
    assert abs(c["volume"] - 0.5) < 1e-12 and abs(c["tets_volume"] - 0.5) < 1e-12


def test_closure_finds_open_and_flipped_triangle_sets():
    pts, tets = meshgen.single_tet()
    v, t = walls.boundary(_tm(pts, tets))
    whole = walls.closure(v, t)
    assert whole["closed"] and whole["consistent"] and whole["faces"] == 4 and whole["edges"] == 6
    assert abs(whole["volume"] - abs(np.linalg.det(pts[1:] - pts[0])) / 6) < 1e-15
    opened = walls.closure(v, t[1:])
    assert not opened["closed"] and opened["open_edges"] == 3 and opened["consistent"]
    flipped = walls.closure(v, np.vstack([t[:1, ::-1], t[1:]]))
    assert flipped["closed"] and not flipped["consistent"] and flipped["misoriented_edges"] == 3
    assert not walls.closure(v, t[:0])["closed"]


def test_walls_where_reaches_the_right_points_past_dropped_ones():
    """Prepare drops unused points (the raw point 0 here), so a raw array reaches the prepared points through
    TetMesh.point_ids: 'f<=0' is the x = 0 face of the cube, 2 n^2 triangles, wound outward (-x)."""
    pts, tets = meshgen.grid_mesh(3, 3, 3)
    pts = np.vstack([[5.0, 5.0, 5.0], pts])
    raw = RawMesh(pts, tets + 1, {"f": pts[:, 0], "g": pts[:, 1]}, "<cube>", {})
    mesh = api.Mesh(raw, "g")
    assert sorted(mesh.prepared().point_ids) == list(range(1, len(pts)))   # raw point 0 is dropped
    v, t = walls.walls(mesh, "f<=0")
    assert len(t) == 18 and (v[:, 0] == 0).all() and len(v) == 16
    p = v[t]
    assert (np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 0] < 0).all()
    # 'f<1': the x = 0 face and, on each of the four side faces, the 12 triangles without a corner at x = 1
    for expr, faces in (("F >= 1", 18), ("f<1", 66), ("f>0", 66), ("f==0.5", 0), ("g<=-1", 0)):
        assert len(walls.walls(mesh, expr)[1]) == faces, expr
    s = walls.surface_for(mesh, where="f<=0")
    # the surface names points and half-faces in the mesh's own order, whatever the device's memory order
    tm = mesh.prepared()
    assert np.array_equal(s.vertices, tm.positions[tm.device_points(s.point_ids)]) and s.rule == "walls: f <= 0"
    assert np.array_equal(np.sort(s.half_faces), s.half_faces)
    assert np.isin(s.half_faces, tm.user_half_faces(tm.boundary)).all()
    before = api.Mesh(raw, "g", order="input")
    assert np.array_equal(before.prepared().tets, tm.in_user_order()[1])
    for a, b in zip(dataclasses.astuple(walls.surface_for(before, where="f<=0")), dataclasses.astuple(s)):
        assert np.array_equal(a, b)


def test_walls_of_a_velocity_vector():
    """A 3-component 'Velocity' (case folded) is the default rule's: zero on the z = 0 face only."""
    pts, tets = meshgen.grid_mesh(2, 2, 2)
    vel = np.stack([pts[:, 2], 0 * pts[:, 2], 2 * pts[:, 2]], axis=1)
    mesh = api.Mesh(RawMesh(pts, tets, {}, "<cube>", {}, vectors={"Velocity": vel}), "constant")
    v, t = walls.walls(mesh)
    assert len(t) == 8 and (v[:, 2] == 0).all()
    assert walls.surface_for(mesh, walls=True).rule.startswith("walls: |Velocity| <= 1e-06 * 2.23607")
    assert len(walls.walls(mesh, "velocity:z>=2")[1]) == 8
    assert len(walls.surface_for(mesh).triangles) == 48


@pytest.mark.parametrize("expr", ["density", "<=1", "density<=abc", "density<=nan", "a<=1<=2", "a=1", "a!=1",
                                  "a=<1", ""])
def test_bad_where_is_a_usage_error(expr):
    with pytest.raises(UsageError, match="is not ARRAY<=VALUE") as e:
        walls.parse_where(expr)
    assert "\n" not in str(e.value)


def test_parse_where():
    assert walls.parse_where(" Density >= -1e3 ") == ("Density", ">=", -1000.0)
    assert walls.parse_where("velocity:0<0.5") == ("velocity:0", "<", 0.5)
    assert walls.parse_where("flag==1") == ("flag", "==", 1.0)


def test_walls_without_velocity_say_to_use_where():
    pts, tets = meshgen.grid_mesh(1, 1, 1)
    mesh = api.Mesh.from_arrays(pts, tets, pts[:, 0], name="temperature")
    with pytest.raises(MeshError, match="only temperature: choose the wall points with --walls-where") as e:
        walls.walls(mesh)
    assert "\n" not in str(e.value)
    with pytest.raises(MeshError, match=r"unknown point array 'speed'; available: temperature"):
        walls.walls(mesh, "speed<=0")
    with pytest.raises(UsageError, match="vfray.Mesh"):
        walls.surface_for(mesh.prepared(), walls=True)


@pytest.fixture(scope="module")
def plot3d():
    return {name: datasets.load(name) for name in WALL_FACES}


@pytest.mark.parametrize("name", list(WALL_FACES))
def test_plot3d_walls(plot3d, name):
    """The measured wall faces; every wall vertex has |v| <= 1e-6 of the largest (in fact exactly 0); the whole
    boundary is closed and encloses its tets, but for the combustor: two of its hexes (i 39, j 0 and 31, k 0)
    are folded, so one of the 5 tets of each has the other sign, and its reorientation leaves 4 interior faces
    and 8 boundary edges wound one way on both sides."""
    mesh = plot3d[name]
    tm = mesh.prepared(warn=False)
    s = walls.surface_for(mesh, walls=True)
    assert len(s.triangles) == WALL_FACES[name]
    speed = mesh.raw.point_data["velocity_magnitude"]
    raw_ids = tm.point_ids[tm.device_points(s.point_ids)]
    assert (speed[raw_ids] <= 1e-6 * speed[tm.point_ids].max()).all()
    assert (speed[raw_ids] == 0).all()
    c = walls.check(tm)
    assert c["closed"] and c["faces"] == len(tm.boundary)
    if name == "combustor":
        assert not c["consistent"] and c["misoriented_edges"] == 8
    else:
        assert c["consistent"] and c["rel_diff"] < 1e-12


def test_surface_export_refuses_an_unknown_suffix(tmp_path):
    pts, tets = meshgen.grid_mesh(1, 1, 1)
    with pytest.raises(OutputError, match=r"\.ply, \.stl, \.obj, \.off, \.glb"):
        walls.export(tmp_path / "x.gltf", *walls.boundary(_tm(pts, tets)))
    walls.export(tmp_path / "x.GLB", *walls.boundary(_tm(pts, tets)))
    assert trimesh.load(tmp_path / "x.GLB", force="mesh", process=False).faces.shape == (12, 3)


@pytest.fixture(scope="module")
def small_vtu(tmp_path_factory):
    pts, tets = meshgen.grid_mesh(3, 3, 3)
    path = tmp_path_factory.mktemp("mesh") / "grid.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": pts[:, 0]}))
    return path


def run(args, capsys):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("suffix", [".ply", ".obj", ".off"])
def test_surface_command_writes_what_trimesh_reads_back(small_vtu, tmp_path, capsys, suffix):
    out = tmp_path / f"b{suffix}"
    code, text, err = run(["surface", small_vtu, "-o", out], capsys)
    assert code == 0, err
    assert text.strip() == f"{out}: 108 faces, 56 vertices, closed; boundary"
    back = trimesh.load(out, process=False, force="mesh")
    assert back.faces.shape == (108, 3) and back.vertices.shape == (56, 3)
    assert back.is_watertight and abs(back.volume - 1) < 1e-6
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]   # no temporary left beside it
    code, text, err = run(["surface", small_vtu, "-o", out, "--walls-where", "f>=1"], capsys)
    assert code == 0 and text.strip().endswith("18 faces, 16 vertices, open (12 open edges); walls: f >= 1"), err
    assert trimesh.load(out, process=False, force="mesh").faces.shape == (18, 3)


def test_surface_command_of_plot3d_walls(tmp_path, capsys):
    p = datasets.paths("blunt_fin")
    out = tmp_path / "walls.stl"
    code, text, err = run(["surface", p["mesh"], "--q", p["q"], "--walls", "-o", out], capsys)
    assert code == 0, err
    assert text.startswith(f"{out}: 4,837 faces, 2,520 vertices, open") and "|velocity_magnitude| <= 1e-06" in text
    assert trimesh.load(out, process=False, force="mesh").faces.shape == (4837, 3)


@pytest.mark.parametrize("args, code, needle", [
    (["-o", "{tmp}/b.vtk"], 1, "cannot write a surface as '.vtk'"),
    (["-o", "{tmp}/b"], 1, "cannot write a surface as 'no suffix'"),
    (["-o", "{tmp}/missing/b.ply"], 1, "output folder does not exist"),
    (["-o", "{tmp}/b.ply", "--walls"], 1, "--walls-where ARRAY<=VALUE"),
    (["-o", "{tmp}/b.ply", "--walls-where", "f<<1"], 2, "is not ARRAY<=VALUE"),
    (["-o", "{tmp}/b.ply", "--walls-where", "g<=1"], 1, "unknown point array 'g'; available: f"),
    (["-o", "{tmp}/b.ply", "--walls-where", "f<0"], 1, "no boundary face is on the walls (f < 0): nothing written"),
    (["-o", "{tmp}/b.ply", "--walls", "--walls-where", "f<0"], 2, "not allowed with argument"),
    ([], 2, "required: -o/--output"),
])
def test_surface_command_errors_are_one_line(small_vtu, tmp_path, capsys, args, code, needle):
    got, out, err = run(["surface", small_vtu, *[a.format(tmp=tmp_path) for a in args]], capsys)
    assert got == code and needle in err, err
    assert len(err.strip().splitlines()) == 1 and not out and not list(tmp_path.iterdir())


def test_info_reports_the_boundary(small_vtu, capsys):
    code, text, err = run(["info", small_vtu], capsys)
    assert code == 0, err
    assert "  boundary:  108 faces, closed, consistently wound; encloses 1 (tets: 1, rel. diff " in text
    code, out, _ = run(["info", small_vtu, "--json"], capsys)
    b = json.loads(out)["boundary"]
    assert b["closed"] and b["consistent"] and b["faces"] == 108 and abs(b["volume"] - 1) < 1e-12
    assert b["rel_diff"] < 1e-12 and abs(b["tets_volume"] - 1) < 1e-12
