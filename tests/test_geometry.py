"""Opaque surfaces in the volume (--surface, --walls): each ray integrates up to the surface's first hit, then
the surface's headlight-shaded colour is composited behind; checked against a float64 ray caster."""

import meshio
import numpy as np
import pytest
import trimesh

import meshgen
import vfray
from vfray.cli import main
from vfray.errors import InputError, UsageError
from vfray.output import read_exr

TAU, VOL = 2.0, np.array([1.0, 0.5, 0.2])          # a constant cube: colour and extinction
TF = {"color": [[0, *VOL], [2, *VOL]], "extinction": [[0, TAU], [2, TAU]]}
SURF = (0.2, 0.4, 0.8)
CAMERAS = {"ortho": dict(eye=(0.8, 0.6, 3.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), ortho=0.62),
           "persp": dict(eye=(0.9, 0.7, 2.6), center=(0.5, 0.5, 0.5), up=(0, 1, 0), fov=40.0)}
N = 29


def _cube():
    pts, tets = meshgen.grid_mesh(6, 6, 6)
    return vfray.Mesh.from_arrays(pts, tets, 1 + pts[:, 0])   # the TF is constant over [0, 2]


def _sphere():
    s = trimesh.creation.icosphere(subdivisions=3, radius=0.28)
    s.apply_translation((0.5, 0.5, 0.45))
    return s


def _rays(cam: vfray.Camera):
    """float64 origins and unit directions of every pixel centre (vfray.camera's mapping)."""
    f, r, u = cam.frame()
    sx, sy = cam.half_extents()
    j, i = np.mgrid[0:cam.height, 0:cam.width]
    x = (2 * i + 1) / cam.width - 1
    y = 1 - (2 * j + 1) / cam.height
    if cam.perspective:
        d = f + (x * sx)[..., None] * r + (y * sy)[..., None] * u
        return np.broadcast_to(cam.eye, d.shape), d / np.linalg.norm(d, axis=-1, keepdims=True)
    return cam.eye + (x * sx)[..., None] * r + (y * sy)[..., None] * u, np.broadcast_to(f, x.shape + (3,))


def _reference(cam, tris, color):
    """(H, W, 4) float64 image and a mask of the rays too near a triangle's edge to call (which facet, hence
    which normal, is a tie there): the unit cube's chord up to the nearest triangle hit, then the hit's colour
    lit by a headlight (ambient 0.25 + diffuse 0.75 |n . d|)."""
    o, d = (a.reshape(-1, 3) for a in _rays(cam))
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (0 - o) / d, (1 - o) / d
    t_in = np.nanmax(np.minimum(t0, t1), axis=1)
    t_out = np.nanmin(np.maximum(t0, t1), axis=1)
    a, b, c = (tris[:, k][None] for k in range(3))
    e1, e2 = b - a, c - a
    p = np.cross(d[:, None], e2)
    det = np.einsum("rfk,rfk->rf", p, np.broadcast_to(e1, p.shape))
    with np.errstate(divide="ignore", invalid="ignore"):
        q = o[:, None] - a
        bu = np.einsum("rfk,rfk->rf", q, p) / det
        qe = np.cross(q, np.broadcast_to(e1, q.shape))
        bv = np.einsum("rfk,rfk->rf", np.broadcast_to(d[:, None], qe.shape), qe) / det
        t = np.einsum("rfk,rfk->rf", qe, np.broadcast_to(e2, qe.shape)) / det
    front = t > (0 if cam.perspective else -np.inf)
    bmin = np.min(np.stack([bu, bv, 1 - bu - bv]), axis=0)
    hit = (bmin >= 0) & front
    t = np.where(hit, t, np.inf)
    k = np.argmin(t, axis=1)
    th = t[np.arange(len(t)), k]
    # a hit within 1e-3 of its facet's edge, or a miss within 1e-3 of some facet (the silhouette)
    near_edge = np.where(np.isfinite(th), bmin[np.arange(len(t)), k] < 1e-3,
                         ((bmin > -1e-3) & front).any(axis=1))
    n = np.cross(e1[0, k], e2[0, k])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    lit = 0.25 + 0.75 * np.abs(np.einsum("rk,rk->r", n, d))
    end = np.minimum(t_out, th)
    length = np.where(t_out > t_in, np.clip(end - t_in, 0, None), 0.0)
    alpha = 1 - np.exp(-TAU * length)
    T = 1 - alpha
    surf = np.isfinite(th)
    rgb = VOL * alpha[:, None] + np.where(surf, T, 0)[:, None] * np.asarray(color) * lit[:, None]
    img = np.concatenate([rgb, (alpha + np.where(surf, T, 0))[:, None]], axis=1)
    return img.reshape(cam.height, cam.width, 4), near_edge.reshape(cam.height, cam.width)


@pytest.mark.parametrize("view", list(CAMERAS))
@pytest.mark.parametrize("sched", ["tile", "ray", pytest.param("face", marks=pytest.mark.slow),
                                   pytest.param("pixlist", marks=pytest.mark.slow)])
def test_a_sphere_inside_a_constant_cube(dev, view, sched):
    """The chord up to the sphere, then its colour behind: every pixel within 1e-5 of the float64 reference
    (measured 1.4e-6 orthographic, 3.4e-6 perspective; the rays that graze a facet edge, where the facet and
    so the normal is a tie, are left out)."""
    sphere = _sphere()
    cam = vfray.Camera(width=N, height=N, **CAMERAS[view])
    img = vfray.render(_cube(), cam, TF, device=dev, scheduler=sched, surface=sphere, surface_color=SURF)
    want, tie = _reference(cam, np.asarray(sphere.triangles, np.float64), SURF)
    assert img.stats["lost_rays"] == 0 and (want[..., 3] > 0.999).sum() > 60   # the sphere is in the picture
    err = np.abs(img.rgba - want).max(axis=-1)
    assert err[~tie].max() < 1e-5, (err[~tie].max(), np.unravel_index(np.argmax(np.where(tie, 0, err)), err.shape))
    assert (~tie).sum() > 0.8 * N * N


@pytest.mark.parametrize("view", ["ortho", pytest.param("persp", marks=pytest.mark.slow)])
def test_the_sphere_in_double_precision(dev, view):
    """The same in float64 kernels: within 1e-12 (measured 9e-15)."""
    sphere = _sphere()
    cam = vfray.Camera(width=N, height=N, **CAMERAS[view])
    img = vfray.render(_cube(), cam, TF, device=dev, surface=sphere, surface_color=SURF, precision="double")
    want, tie = _reference(cam, np.asarray(sphere.triangles, np.float64), SURF)
    assert np.abs(img.rgba - want).max(axis=-1)[~tie].max() < 1e-12


def test_surfaces_in_front_of_and_behind_the_mesh(dev):
    """A square in front of the cube hides it (only its colour, alpha 1); one behind shows through what the
    volume lets pass; two files given as a list are one surface."""
    front = trimesh.Trimesh([[0.2, 0.2, 1.5], [0.8, 0.2, 1.5], [0.8, 0.8, 1.5], [0.2, 0.8, 1.5]],
                            [[0, 1, 2], [0, 2, 3]], process=False)
    back = front.copy()
    back.vertices[:, 2] = -0.5
    cam = vfray.Camera(eye=(0.5, 0.5, 3.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=9, height=9, ortho=0.5)
    img = vfray.render(_cube(), cam, TF, device=dev, surface=[front, back], surface_color=SURF)
    np.testing.assert_allclose(img.rgba[4, 4], [*SURF, 1.0], atol=1e-6)           # lit = 1: facing the eye
    behind = vfray.render(_cube(), cam, TF, device=dev, surface=back, surface_color=SURF).rgba[4, 4]
    a = 1 - np.exp(-TAU)
    np.testing.assert_allclose(behind, [*(VOL * a + (1 - a) * np.asarray(SURF)), 1.0], atol=2e-6)


def test_walls_are_the_boundary_faces_where_velocity_is_zero(dev, device_spec, tmp_path):
    """`--walls` on a box whose velocity vanishes on its z = 0 face: seen from below, the wall; from above, the
    box's volume with the wall behind it. The command line and the API give the same image."""
    pts, tets = meshgen.grid_mesh(4, 4, 4)
    vel = np.stack([pts[:, 2], 0 * pts[:, 2], pts[:, 2] ** 2], 1)
    path = tmp_path / "box.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)], point_data={"velocity": vel, "s": 1 + pts[:, 0]}))
    mesh = vfray.load(path, scalar="s")
    below = vfray.Camera(eye=(0.5, 0.5, -2.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=9, height=9, ortho=0.4)
    above = vfray.Camera(eye=(0.5, 0.5, 3.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=9, height=9, ortho=0.4)
    img = vfray.render(mesh, below, TF, device=dev, walls=True, surface_color=SURF)
    np.testing.assert_allclose(img.rgba[4, 4], [*SURF, 1.0], atol=1e-6)
    top = vfray.render(mesh, above, TF, device=dev, walls=True, surface_color=SURF)
    a = 1 - np.exp(-TAU)
    np.testing.assert_allclose(top.rgba[4, 4], [*(VOL * a + (1 - a) * np.asarray(SURF)), 1.0], atol=2e-6)
    (tmp_path / "tf.json").write_text(__import__("json").dumps(TF))
    assert main(["render", str(path), "--scalar", "s", "--tf", str(tmp_path / "tf.json"), "--eye", "0.5", "0.5",
                 "3", "--center", "0.5", "0.5", "0.5", "--up", "0", "1", "0", "--ortho", "0.4", "--width", "9",
                 "--height", "9", "--walls", "--surface-color", *map(str, SURF), "-o", str(tmp_path / "w.exr"),
                 "--device", device_spec, "--quiet"]) == 0
    np.testing.assert_array_equal(read_exr(tmp_path / "w.exr"), top.rgba)


def test_surface_file_from_the_command_line(tmp_path, device_spec, dev):
    sphere = _sphere()
    sphere.export(tmp_path / "ball.stl")
    pts, tets = meshgen.grid_mesh(6, 6, 6)
    meshio.write(str(tmp_path / "cube.vtu"), meshio.Mesh(pts, [("tetra", tets)], point_data={"s": pts[:, 0]}))
    out = tmp_path / "o.exr"
    assert main(["render", str(tmp_path / "cube.vtu"), "--width", "20", "--height", "20", "--surface",
                 str(tmp_path / "ball.stl"), "-o", str(out), "--device", device_spec, "--quiet"]) == 0
    mesh = vfray.load(tmp_path / "cube.vtu")
    want = vfray.render(mesh, vfray.Camera.view(mesh, "auto", 20, 20), device=dev, surface=tmp_path / "ball.stl")
    np.testing.assert_array_equal(read_exr(out), want.rgba)


def test_surface_errors_are_one_line(tmp_path, dev):
    mesh = _cube()
    with pytest.raises(InputError, match=r"surface file not found \(.*nope\.stl\)"):
        vfray.render(mesh, device=dev, surface=tmp_path / "nope.stl")
    (tmp_path / "bad.stl").write_bytes(b"solid x\nfacet broken\n")
    with pytest.raises(InputError, match=r"bad\.stl") as err:
        vfray.render(mesh, device=dev, surface=tmp_path / "bad.stl")
    assert "\n" not in str(err.value)
    with pytest.raises(UsageError, match=r"--surface-color takes R G B in \[0, 1\]"):
        vfray.render(mesh, device=dev, surface=_sphere(), surface_color=(2, 0, 0))
    with pytest.raises(UsageError, match="walls"):
        vfray.render(mesh.prepared(), device=dev, walls=True)
