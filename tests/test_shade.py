"""Shaded volumes (cl/vf_shade.h, `--shade`): vtkVolumeProperty's model, exact within the integral.

A linear field has one gradient everywhere, so with a constant colour and extinction every pixel is
(A c + B) alpha with A = ambient + diffuse |n.l| and B = specular |n.h|^power: the analytic answer. Random meshes
and transfer functions are checked against the float64 reference (tests/reference_features.py, the same model),
and the packets against the scalar walk, bitwise."""

import numpy as np
import pytest

import reference
import vfray
from helpers import hex_block, reference_image, wavy_box_scene
from vfray import tf as tfmod
from vfray.camera import Camera
from vfray.errors import UsageError
from vfray.options import RenderOptions
from vfray.readers.cells import split_hexahedra

TOL = 2e-4
GRAD = np.array([0.3, -0.5, 0.8])   # the linear field's gradient
C = np.array([0.8, 0.5, 0.2])
TAU = 1.2


def _box(n=4, values=None):
    pts, hexes = hex_block(n, n, n, seed=3)
    pts = pts / n
    return vfray.Mesh.from_arrays(pts, split_hexahedra(hexes), pts @ GRAD if values is None else values)


def _flat_tf():
    lo, hi = -1.0, 2.0
    return tfmod.TransferFunction(np.array([[lo, *C], [hi, *C]]), np.array([[lo, TAU], [hi, TAU]]))


def _analytic(light, view, k):
    """(A, B) of the linear field for a light travelling along LIGHT (None: the headlight, along VIEW)."""
    n = GRAD / np.linalg.norm(GRAD)
    v = -np.asarray(view, np.float64) / np.linalg.norm(view)        # toward the eye
    lt = v if light is None else -np.asarray(light, np.float64) / np.linalg.norm(light)
    h = (lt + v) / np.linalg.norm(lt + v)
    return k["ambient"] + k["diffuse"] * abs(n @ lt), k["specular"] * abs(n @ h) ** k["specular_power"]


K = {"ambient": 0.1, "diffuse": 0.7, "specular": 0.2, "specular_power": 10.0}


@pytest.mark.parametrize("scheduler", ["ray@1", "tile"])
@pytest.mark.parametrize("light", [None, (1.0, 2.0, -3.0)])
def test_a_linear_field_is_lit_as_the_analytic_answer(dev, light, scheduler):
    name, _, packet = scheduler.partition("@")
    kw = {"packet": int(packet)} if packet else {}
    mesh = _box()
    eye, center = np.array([0.5, 0.5, 6.0]), np.array([0.5, 0.5, 0.5])
    cam = Camera(eye=eye, center=center, up=(0, 1, 0), width=24, height=24, ortho=0.4)   # inside the box
    lit = vfray.render(mesh, cam, _flat_tf(), shade=True, light=light, device=dev, scheduler=name, **kw)
    flat = vfray.render(mesh, cam, _flat_tf(), device=dev, scheduler=name, **kw)
    assert np.array_equal(lit.rgba[..., 3], flat.rgba[..., 3])   # shading leaves alpha alone
    a, b = _analytic(light, center - eye, K)
    alpha = flat.rgba[..., 3:].astype(np.float64)
    assert abs(float(alpha.min()) - (1 - np.exp(-TAU))) < 1e-5   # every ray crosses the whole box
    assert float(np.abs(lit.rgba[..., :3] - (a * C + b) * alpha).max()) <= TOL
    assert float(np.abs(flat.rgba[..., :3] - C * alpha).max()) <= TOL


def test_perspective_rays_each_take_their_own_headlight(dev):
    """A perspective headlight runs along each ray: the analytic answer per pixel, from that ray's direction."""
    mesh = _box()
    eye = np.array([0.5, 0.5, 3.0])
    cam = Camera(eye=eye, center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=16, height=16, fov=12)
    lit = vfray.render(mesh, cam, _flat_tf(), shade=True, device=dev)
    f, r, u = cam.frame()
    W = H = 16
    x = (2 * np.arange(W) + 1) / W - 1
    y = 1 - (2 * np.arange(H) + 1) / H
    sy = np.tan(np.radians(12) / 2)
    d = f + (x[None, :, None] * sy) * r + (y[:, None, None] * sy) * u
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    n = GRAD / np.linalg.norm(GRAD)
    cos = np.abs(d @ n)
    expect = (K["ambient"] + K["diffuse"] * cos)[..., None] * C + (K["specular"] * cos ** 10)[..., None]
    alpha = lit.rgba[..., 3:].astype(np.float64)
    assert float(np.abs(lit.rgba[..., :3] - expect * alpha).max()) <= TOL


@pytest.mark.parametrize("fov", [None, 35])
def test_shaded_frames_match_the_float64_reference(dev, fov):
    mesh, tm, tf, cam = wavy_box_scene(1, (0.6, 3.0, 1.0), fov)
    for opts in ({}, {"light": (0.3, 1.0, -0.6), "specular_power": 7.5, "ambient": 0.2}):
        img = vfray.render(mesh, cam, tf, shade=True, device=dev, **opts)
        shade = reference.Shade(**{k: v for k, v in opts.items()})
        ref = reference_image(tm, cam, tf.to_dict(), features=reference.Features(shade=shade))
        assert float(np.abs(img.rgba - ref).max()) <= TOL, opts
        plain = reference_image(tm, cam, tf.to_dict())
        assert float(np.abs(ref - plain).max()) > 0.05   # the light changes the picture


@pytest.mark.parametrize("scheduler", ["ray", "tile", "face"])
@pytest.mark.parametrize("fov", [None, 40])
def test_shaded_packets_are_bitwise_the_scalar_walk(dev, scheduler, fov):
    rng = np.random.default_rng(2)
    pts, hexes = hex_block(5, 4, 3, seed=2)
    values = np.sin(pts[:, 0]) + 0.3 * pts[:, 1] * pts[:, 2] + 0.01 * rng.random(len(pts))
    values[:20] = 0.5   # some tets of constant value: unshaded
    mesh = vfray.Mesh.from_arrays(pts, split_hexahedra(hexes), values)
    kw = dict(ortho=3.5) if fov is None else dict(fov=fov)
    cam = Camera(eye=(9.0, -6.0, 11.0), center=(2.5, 2.0, 1.5), up=(0, 0, 1), width=40, height=40, **kw)
    for opts in ({}, {"light": (1.0, 2.0, -3.0), "specular_power": 7.5}):
        one = vfray.render(mesh, cam, shade=True, device=dev, scheduler=scheduler, packet=1, **opts)
        for w in (4, 16):   # (8 as well in tests/test_packet.py's sweep of the unshaded walk)
            got = vfray.render(mesh, cam, shade=True, device=dev, scheduler=scheduler, packet=w, **opts)
            assert np.array_equal(got.rgba, one.rgba), (opts, w)
            assert got.stats["cell_steps"] == one.stats["cell_steps"]


def test_shading_options_are_checked(dev):
    o = RenderOptions.of(shade=True, specular_power=20, light=(0, 0, -2))
    assert o.shade_params() == {"ambient": 0.1, "diffuse": 0.7, "specular": 0.2, "specular_power": 20.0,
                                "light": (0.0, 0.0, -2.0)}
    assert o.defines()["VF_SHADE"] and RenderOptions.of().shade_params() is None
    assert o.argv()[o.argv().index("--shade"):] == ["--shade", "--specular-power", "20.0", "--light", "0.0", "0.0",
                                                    "-2.0"]
    with pytest.raises(UsageError, match="ambient shape the shading: add shade=True"):
        RenderOptions.of(ambient=0.3)
    with pytest.raises(UsageError, match="light must be a direction"):
        RenderOptions.of(shade=True, light=(0, 0, 0))
    with pytest.raises(UsageError, match="diffuse must be a finite number"):
        RenderOptions.of(shade=True, diffuse=-1)
    pts, hexes = hex_block(2, 2, 2)
    cells = vfray.Mesh.from_arrays(pts, split_hexahedra(hexes), cell_scalar=np.arange(48.0))
    with pytest.raises(UsageError, match="shade needs point data"):
        vfray.render(cells, shade=True, device=dev)


@pytest.mark.parametrize("light", [None, (0.4, -1.0, -0.7)])
def test_surfaces_take_the_volumes_light_under_shade(dev, light):
    """A surface inside the volume, lit by the same model (and its white highlight) under shade=True."""
    rng = np.random.default_rng(8)
    pts, hexes = hex_block(4, 4, 4, seed=4)
    pts = pts / 4
    values = np.sin(3 * pts[:, 0]) + pts[:, 1] + 0.01 * rng.random(len(pts))
    mesh = vfray.Mesh.from_arrays(pts, split_hexahedra(hexes), values)
    tm = mesh.prepared()
    tri = np.array([[0.1, 0.1, 0.3], [0.9, 0.2, 0.6], [0.5, 0.9, 0.45]])
    cam = Camera(eye=(1.8, -1.2, 2.6), center=(0.5, 0.5, 0.5), up=(0, 0, 1), width=40, height=36, ortho=0.7)
    tf = tfmod.TransferFunction(np.array([[-1.0, 0.9, 0.2, 0.1], [2.0, 0.2, 0.3, 1.0]]),
                                np.array([[-1.0, 0.5], [2.0, 1.5]]))
    color = (0.9, 0.7, 0.3)
    img = vfray.render(mesh, cam, tf, shade=True, light=light, surface=(tri, [[0, 1, 2]]), surface_color=color,
                       device=dev)
    features = reference.Features(shade=reference.Shade(light=light),
                                  surfaces=(reference.Surface(tri, np.array([[0, 1, 2]]), color),))
    ref = reference_image(tm, cam, tf.to_dict(), features=features)
    assert float(np.abs(img.rgba - ref).max()) <= TOL


def test_a_surface_with_its_own_normals_is_shaded_smooth(dev, tmp_path):
    """A sphere written with its vertex normals (OBJ `vn`): under shade=True they are interpolated across each
    triangle (against the float64 reference's smooth surface), where the flat one shows its facets."""
    import trimesh

    rng = np.random.default_rng(8)
    pts, hexes = hex_block(4, 4, 4, seed=4)
    pts = pts / 4
    mesh = vfray.Mesh.from_arrays(pts, split_hexahedra(hexes), np.sin(3 * pts[:, 0]) + 0.01 * rng.random(len(pts)))
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    ball.apply_translation((0.5, 0.5, 0.5))
    normals = (ball.vertices - 0.5) / np.linalg.norm(ball.vertices - 0.5, axis=1, keepdims=True)
    path = tmp_path / "ball.obj"
    trimesh.Trimesh(ball.vertices, ball.faces, vertex_normals=normals, process=False).export(path)
    cam = Camera(eye=(1.8, -1.2, 2.6), center=(0.5, 0.5, 0.5), up=(0, 0, 1), width=40, height=36, ortho=0.7)
    tf = tfmod.TransferFunction(np.array([[-1.0, 0.9, 0.2, 0.1], [2.0, 0.2, 0.3, 1.0]]),
                                np.array([[-1.0, 0.3], [2.0, 0.8]]))
    img = vfray.render(mesh, cam, tf, shade=True, surface=str(path), device=dev)
    v, t = np.asarray(ball.vertices), np.asarray(ball.faces)
    smooth = reference.Features(shade=reference.Shade(), surfaces=(reference.Surface(v, t, normals=normals),))
    flat = reference.Features(shade=reference.Shade(), surfaces=(reference.Surface(v, t),))
    ref = reference_image(mesh.prepared(), cam, tf.to_dict(), features=smooth)
    assert float(np.abs(img.rgba - ref).max()) <= TOL
    assert float(np.abs(ref - reference_image(mesh.prepared(), cam, tf.to_dict(), features=flat)).max()) > 0.02
    plain = vfray.render(mesh, cam, tf, surface=str(path), device=dev)   # without shade: today's flat headlight
    ref_plain = reference_image(mesh.prepared(), cam, tf.to_dict(), features=reference.Features(
        surfaces=(reference.Surface(v, t),)))
    assert float(np.abs(plain.rgba - ref_plain).max()) <= TOL
