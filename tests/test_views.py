"""Named views, the default view (the largest orthographic silhouette) and the camera verbs."""

import math

import meshio
import numpy as np
import pytest

import meshgen
import vfray
from vfray import views
from vfray.camera import Camera, project_pixels
from vfray.cli import main
from vfray.errors import CameraError
from vfray.output import read_exr


def _box(lo, hi, n=(3, 3, 3)):
    pts, tets = meshgen.grid_mesh(*n)
    pts = np.asarray(lo) + pts * (np.asarray(hi, float) - lo)
    return vfray.Mesh.from_arrays(pts, tets, pts[:, 0] + pts[:, 1])


def _areas(mesh):
    tm = mesh.prepared()
    tris = views.boundary_triangles(tm)
    cell = 2 * views._radius(tm.bounds)[1] / views.SILHOUETTE_GRID
    return {v: views.silhouette_area(tris, *views.VIEWS[v], cell) for v in views.VIEWS}


def test_silhouette_areas_of_a_cube_are_its_projections():
    """The unit cube: 1 along each axis, sqrt(3) (a regular hexagon) along the diagonal, to 2 % (the grid
    is 160 cells across the bounding sphere); a view and its opposite alike."""
    a = _areas(_box((0, 0, 0), (1, 1, 1)))
    for v in ("+z", "-z", "+y", "-y", "+x", "-x"):
        assert a[v] == pytest.approx(1.0, rel=0.02), v
    assert a["iso"] == pytest.approx(math.sqrt(3), rel=0.02)
    assert a["+z"] == a["-z"]


@pytest.mark.parametrize("lo, hi, want", [
    ((0, 0, 0), (2, 2, 0.05), "+z"),      # a plate across z: seen broadside from +z
    ((0, 0, 0), (0.05, 2, 2), "+x"),      # across x: from +x, though +z comes first in the order
    ((0, 0, 0), (2, 0.05, 2), "+y"),
    ((0, 0, 0), (1, 1, 1), "iso"),        # a cube: the diagonal sees three faces
])
def test_the_default_view_has_the_largest_silhouette(lo, hi, want):
    mesh = _box(lo, hi)
    assert views.auto_view(mesh.prepared()) == want
    assert Camera.view(mesh).describe() == Camera.view(mesh, want).describe()


def test_ties_go_to_the_first_in_order():
    """A plate in the plane x = y: +x and +y see the same area, +z and iso see it edge-on: +y wins."""
    pts, tets = meshgen.grid_mesh(4, 4, 2)
    u, w, t = pts[:, 0], pts[:, 1], 0.02 * pts[:, 2]
    plate = np.stack([u / math.sqrt(2) + t / math.sqrt(2), u / math.sqrt(2) - t / math.sqrt(2), w], axis=1)
    a = _areas(vfray.Mesh.from_arrays(plate, tets, u))
    assert a["+x"] == pytest.approx(a["+y"], rel=views.TIE) and a["+z"] < 0.1 * a["+x"]
    assert views.auto_view(vfray.Mesh.from_arrays(plate, tets, u).prepared()) == "+y"


def test_the_slac_pillbox_is_not_seen_edge_on(data_dir):
    """The first picture: the pillbox's thin wedge from +z shows nothing; the default turns to it."""
    mesh = vfray.datasets.load("slac_pillbox")
    a = _areas(mesh)
    assert views.auto_view(mesh.prepared()) == "+x" and a["+z"] < 0.05 * a["+x"]


@pytest.mark.parametrize("name", list(views.VIEWS))
@pytest.mark.parametrize("fov", [None, 35.0])
def test_each_view_frames_the_whole_mesh(name, fov):
    """Every point projects inside the frame (orthographic: the silhouette fills it to the margin along one
    axis; perspective: the bounding sphere fits), looking along the view's direction with its up."""
    mesh = _box((-1, 2, 0), (3, 3, 0.5))
    cam = Camera.view(mesh, name, 64, 48, fov=fov)
    px = project_pixels(cam, mesh.points)
    assert (px[:, 0] > -0.5).all() and (px[:, 0] < 63.5).all() and (px[:, 1] > -0.5).all() and (px[:, 1] < 47.5).all()
    if fov is None:
        span = max(np.ptp(px[:, 0]) / 64, np.ptp(px[:, 1]) / 48)
        assert span == pytest.approx(1 / views.MARGIN, rel=1e-9)   # framed tight, with the margin
    direction, up = (np.asarray(v, float) for v in views.VIEWS[name])
    f = cam.frame()[0]
    assert np.allclose(f, -direction / np.linalg.norm(direction)) and np.allclose(cam.up, up)


def test_unknown_view_names_the_views():
    with pytest.raises(CameraError, match=r"unknown view 'top'; views: auto, \+z, -z, \+y, -y, \+x, -x, iso"):
        Camera.view(_box((0, 0, 0), (1, 1, 1)), "top")


def test_verbs():
    """azimuth turns the eye about up through the centre; elevation raises it toward up, clamped to 89°;
    zoom narrows the frame (orthographic half-height, perspective tan(fov/2))."""
    cam = Camera(eye=(0, 0, 5), center=(0, 0, 0), up=(0, 1, 0), width=8, height=8, ortho=2.0)
    turned = cam.azimuth(90)
    assert np.allclose(turned.eye, (5, 0, 0)) and np.allclose(turned.center, 0) and np.allclose(turned.up, cam.up)
    assert np.allclose(cam.azimuth(-90).azimuth(90).eye, cam.eye)
    up30 = cam.elevation(30)
    assert np.allclose(up30.eye, 5 * np.array([0, math.sin(math.radians(30)), math.cos(math.radians(30))]))
    top = cam.elevation(120)
    assert math.degrees(math.asin(top.eye[1] / 5)) == pytest.approx(89.0)
    assert np.linalg.norm(top.eye) == pytest.approx(5.0)
    assert math.degrees(math.asin(cam.elevation(-200).eye[1] / 5)) == pytest.approx(-89.0)
    assert cam.zoom(4).ortho == 0.5
    persp = Camera(eye=(0, 0, 5), center=(0, 0, 0), up=(0, 1, 0), width=8, height=8, fov=60.0)
    assert math.tan(math.radians(persp.zoom(2).fov) / 2) == pytest.approx(math.tan(math.radians(30)) / 2)
    with pytest.raises(CameraError, match="--zoom must be a positive factor"):
        cam.zoom(0)


def test_command_line_views_and_verbs(tmp_path, dev, device_spec):
    """`--view +x --azimuth 30 --elevation 20 --zoom 1.5` is the API's camera with those verbs in that order,
    bitwise the same image; --view with --eye, or an unknown view, is a usage error (exit 2)."""
    pts, tets = meshgen.grid_mesh(3, 2, 2)
    s = pts[:, 0] + 0.3 * pts[:, 2]
    meshio.write(str(tmp_path / "m.vtu"), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": s}))
    args = ["render", str(tmp_path / "m.vtu"), "--width", "24", "--height", "20", "--device", device_spec,
            "--quiet", "--stats", str(tmp_path / "s.json")]
    assert main(args + ["-o", str(tmp_path / "a.exr"), "--view", "+x", "--azimuth", "30", "--elevation", "20",
                        "--zoom", "1.5"]) == 0
    mesh = vfray.load(tmp_path / "m.vtu")
    cam = Camera.view(mesh, "+x", 24, 20).azimuth(30).elevation(20).zoom(1.5)
    img = vfray.render(mesh, cam, device=dev)
    assert img.rgba.any() and np.array_equal(read_exr(tmp_path / "a.exr"), img.rgba)
    assert main(args + ["-o", str(tmp_path / "n.exr"), "--view", "-x"]) == 0   # not taken for an option
    np.testing.assert_array_equal(read_exr(tmp_path / "n.exr"),
                                  vfray.render(mesh, Camera.view(mesh, "-x", 24, 20), device=dev).rgba)
    assert main(args + ["-o", str(tmp_path / "b.exr"), "--view", "+x", "--eye", "1", "2", "3"]) == 2
    assert main(args + ["-o", str(tmp_path / "c.exr"), "--view", "top"]) == 2
    assert not (tmp_path / "b.exr").exists() and not (tmp_path / "c.exr").exists()
