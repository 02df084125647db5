"""Clip planes (vfray.look, cl/vf_frame.h frag_limits): each ray's interval is cut exactly to what every plane
keeps, so the chord a ray integrates is the clipped one.  A box of constant extinction TAU gives each pixel
alpha = 1 - exp(-TAU L): L, recovered from alpha, is checked against the analytic chord of the clipped box, and
whole frames against the float64 reference clipped the same way."""

import numpy as np
import pytest

import reference
import vfray
from helpers import hex_block, reference_image
from vfray import tf as tfmod
from vfray.api import Renderer
from vfray.camera import Camera
from vfray.errors import UsageError
from vfray.options import RenderOptions
from vfray.readers.cells import split_hexahedra

pytestmark = pytest.mark.filterwarnings("ignore:.*is constant.*:UserWarning")   # the boxes' uniform density
TAU = 1.5
CHORD_TOL = 1e-5   # of the box's extent (1)


def _box(n=4, seed=None, values=None):
    """The unit box of n^3 hexes split into tets (SEED shuffles the vertex ids), a constant field by default."""
    pts, hexes = hex_block(n, n, n, seed=seed)
    return vfray.Mesh.from_arrays(pts / n, split_hexahedra(hexes), np.full(len(pts), 0.5) if values is None else values)


def _tf():
    return tfmod.TransferFunction(np.array([[0.0, 1, 1, 1], [1.0, 1, 1, 1]]), np.array([[0.0, TAU], [1.0, TAU]]))


def _chords(img):
    return -np.log1p(-np.asarray(img[..., 3], np.float64)) / TAU


def _pixel_xy(cam):
    """World (x, y) of each pixel centre of an orthographic camera looking down -z (up +y) at (0.5, 0.5)."""
    W, H, half = cam.width, cam.height, cam.ortho
    x = 0.5 + ((2 * np.arange(W) + 1) / W - 1) * half * W / H
    y = 0.5 + (1 - (2 * np.arange(H) + 1) / H) * half
    return np.meshgrid(x, y)


CASES = {
    "z <= 0.6": (dict(clip=[(0, 0, 1, 0.6)]), lambda x, y: np.where(_inside(x, y), 0.6, 0.0)),
    "x + z <= 1": (dict(clip=[(1, 0, 1, 1.0)]), lambda x, y: np.where(_inside(x, y), np.clip(1 - x, 0, 1), 0.0)),
    "-z <= -0.25, z <= 0.5": (dict(clip=[(0, 0, -1, -0.25), (0, 0, 1, 0.5)]),
                              lambda x, y: np.where(_inside(x, y), 0.25, 0.0)),
    "box": (dict(clip_box=(0.2, 0.3, 0.1, 0.8, 0.9, 0.7)),
            lambda x, y: np.where((x > 0.2) & (x < 0.8) & (y > 0.3) & (y < 0.9), 0.6, 0.0)),
    "parallel, all out": (dict(clip=[(1, 0, 0, -0.5)]), lambda x, y: np.zeros_like(x)),
}


def _inside(x, y):
    return (x > 0) & (x < 1) & (y > 0) & (y < 1)


@pytest.mark.parametrize("scheduler", ["auto", "ray@1", "tile@16", "face@8"])
@pytest.mark.parametrize("case", list(CASES))
def test_clipped_chords_are_the_analytic_ones(dev, case, scheduler):
    opts, chord = CASES[case]
    name, _, packet = scheduler.partition("@")
    cam = Camera(eye=(0.5, 0.5, 5.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=41, height=37, ortho=0.62)
    img = Renderer(_box(), dev).render(cam, _tf(), scheduler=name, **opts,
                                       **({"packet": int(packet)} if packet else {}))
    x, y = _pixel_xy(cam)
    expect = chord(x, y)
    # pixels whose centre lies on the box's side (within rounding) are left out: they are neither in nor out
    edge = np.zeros_like(x, bool)
    for v in (0.0, 1.0, 0.2, 0.8, 0.3, 0.9):
        edge |= (np.abs(x - v) < 1e-6) | (np.abs(y - v) < 1e-6)
    err = np.abs(_chords(img.rgba) - expect)[~edge]
    assert err.max() <= CHORD_TOL, f"{case}, {scheduler}: chord off by {err.max():.2e}"
    assert img.stats["lost_rays"] == 0


@pytest.mark.parametrize("fov", [None, 40])
def test_clipped_frames_match_the_float64_reference(dev, fov):
    mesh = _box(5, seed=7, values=np.random.default_rng(1).random(216))
    tm = mesh.prepared()
    tf = tfmod.TransferFunction(np.array([[0.0, 1, 0.2, 0.1], [0.5, 0.1, 0.9, 0.3], [1.0, 0.2, 0.3, 1]]),
                                np.array([[0.0, 0.5], [0.6, 4.0], [1.0, 1.0]]))
    kw = dict(ortho=0.75) if fov is None else dict(fov=fov)
    cam = Camera(eye=(2.2, -1.4, 2.9), center=(0.5, 0.5, 0.5), up=(0, 0, 1), width=48, height=40, **kw)
    planes = [(1.0, 0.3, -0.2, 0.55), (-0.2, 1.0, 0.4, 0.8)]
    box = (0.1, 0.05, 0.15, 0.95, 0.9, 0.85)
    img = Renderer(mesh, dev).render(cam, tf, clip=planes, clip_box=box)
    ref = reference_image(tm, cam, tf.to_dict(), features=reference.Features(clip=tuple(planes), clip_box=box))
    assert float(np.abs(img.rgba - ref).max()) <= 2e-4
    assert ref[..., 3].max() > 0.3 and (ref[..., 3] < 1e-9).sum() > 0   # something was clipped away, not all


def test_clip_options_are_checked_and_round_trip():
    opts = RenderOptions.of(clip=[(0, 0, 1, 0.5), [1, 2, 3, 4]], clip_box=[0, 0, 0, 1, 1, 1])
    assert opts.clip == ((0.0, 0.0, 1.0, 0.5), (1.0, 2.0, 3.0, 4.0)) and opts.defines()["VF_CLIP"]
    argv = opts.argv()
    assert argv[argv.index("--clip"):] == ["--clip", "0.0", "0.0", "1.0", "0.5", "--clip", "1.0", "2.0", "3.0", "4.0",
                           "--clip-box", "0.0", "0.0", "0.0", "1.0", "1.0", "1.0"]
    assert len(opts.clip_planes()) == 8 and RenderOptions.of().clip_planes() is None
    assert "VF_CLIP" not in RenderOptions.of().defines()
    with pytest.raises(UsageError, match="clip plane 1: the plane's normal"):
        RenderOptions.of(clip=[(0, 0, 0, 1)])
    with pytest.raises(UsageError, match="four finite numbers"):
        RenderOptions.of(clip=[(0, 0, 1, float("nan"))])
    with pytest.raises(UsageError, match="lower corner"):
        RenderOptions.of(clip_box=(0, 0, 1, 1, 1, 0))


def test_the_command_line_clips_as_the_library_does(tmp_path, device_spec):
    import meshio

    from vfray.cli import main
    from vfray.output import read_exr

    pts, hexes = hex_block(4, 4, 4)
    meshio.write(str(tmp_path / "box.vtu"), meshio.Mesh(pts / 4, [("tetra", split_hexahedra(hexes))],
                                                         point_data={"f": np.full(len(pts), 0.5)}))
    out = tmp_path / "c.exr"
    assert main(["render", str(tmp_path / "box.vtu"), "--scalar", "f", "--eye", "0.5", "0.5", "5", "--center",
                 "0.5", "0.5", "0.5", "--up", "0", "1", "0", "--ortho", "0.62", "--width", "24", "--height", "20",
                 "--clip", "0", "0", "1", "0.6", "--tf", '{"color": [[0, 1, 1, 1], [1, 1, 1, 1]], '
                 f'"extinction": [[0, {TAU}], [1, {TAU}]]}}', "--device", device_spec, "-o", str(out),
                 "--quiet"]) == 0
    img = read_exr(out)
    assert abs(float(_chords(img)[10, 12]) - 0.6) <= CHORD_TOL


@pytest.mark.parametrize("fov", [None, 40])
def test_clip_planes_cut_surfaces_too(dev, fov):
    """Where the planes cut a surface away, the rays go on through the volume behind it (the float64 reference
    clips both alike)."""
    from helpers import wavy_box_scene

    mesh, tm, tf, cam = wavy_box_scene(2, (0.5, 2.0, 0.8), fov)
    tri = np.array([[0.05, 0.1, 0.3], [0.95, 0.15, 0.65], [0.5, 0.95, 0.45]])
    plane = (1.0, 0.3, 0.0, 0.6)
    img = Renderer(mesh, dev).render(cam, tf, clip=[plane], surface=(tri, [[0, 1, 2]]), surface_color=(0.9, 0.8, 0.2))
    features = reference.Features(clip=(plane,), surfaces=(reference.Surface(tri, np.array([[0, 1, 2]]),
                                                                               (0.9, 0.8, 0.2)),))
    ref = reference_image(tm, cam, tf.to_dict(), features=features)
    assert float(np.abs(img.rgba - ref).max()) <= 2e-4
    uncut = reference_image(tm, cam, tf.to_dict(), features=reference.Features(
        surfaces=(reference.Surface(tri, np.array([[0, 1, 2]]), (0.9, 0.8, 0.2)),)))
    assert float(np.abs(ref - uncut).max()) > 0.1   # the cut shows
