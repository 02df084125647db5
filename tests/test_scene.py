"""A scene back to the command line (vfray.scene): the `vfray render` line it writes renders bitwise what the
library rendered; render options round-trip through their flags; --tf takes the JSON inline."""

import json

import meshio
import numpy as np
import pytest
import trimesh

import meshgen
import vfray
from vfray.cli import build_parser, main
from vfray.errors import TransferFunctionError, UsageError
from vfray.options import RenderOptions
from vfray.output import read_exr
from vfray.scene import MeshSource, camera_argv, command_line, command_text


@pytest.fixture(scope="module")
def scene_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("scene")
    pts, tets = meshgen.block_with_hole(6, 3)
    mesh = d / "hole.vtu"
    meshio.write(str(mesh), meshio.Mesh(pts, [("tetra", tets)],
                                        point_data={"f": np.sin(3 * pts[:, 0]) + pts[:, 1] * pts[:, 2]}))
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.12)
    ball.apply_translation((0.5, 0.5, 0.2))
    ball.export(d / "ball.stl")
    return mesh, d / "ball.stl"


def _channels(path):
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        return {name: np.asarray(c.pixels) for name, c in f.channels().items()}


@pytest.mark.parametrize("kind", ["perspective", "ortho"])
def test_command_line_renders_the_scene_bitwise(scene_files, tmp_path, device_spec, kind):
    """The library's render_to_file and the command line vfray.scene writes for the same scene: the same
    pixels and AOV channels, bit for bit (camera floats, an inline TF, scheduler parameters, a surface)."""
    mesh_path, ball = scene_files
    source = MeshSource(str(mesh_path), scalar="f")
    mesh = source.load()
    cam = vfray.Camera.view(mesh, "iso", 37, 29, fov=31.7 if kind == "perspective" else None)
    cam = cam.azimuth(17.3).zoom(1.37)
    tf = vfray.TransferFunction.preset("viridis", mesh.prepared(), opacity="ramp")
    opts = RenderOptions.of("tile", tiles=3, face_cache="hash", aov="depth,steps", surface=str(ball),
                            surface_color=(0.9, 0.31, 0.2), max_memory="6G")
    lib = tmp_path / "lib.exr"
    vfray.Renderer(mesh, device_spec).render_to_file(lib, cam, tf, options=opts)
    cli = tmp_path / "cli.exr"
    argv = command_line(source, cam, tf, opts, output=str(cli), device=device_spec)
    assert main([*argv, "--quiet"]) == 0, command_text(argv)
    a, b = _channels(lib), _channels(cli)
    assert sorted(a) == sorted(b) and {"Z", "steps"} <= set(a)
    for name in a:
        assert np.array_equal(a[name], b[name]), name
    assert read_exr(lib)[..., 3].max() > 0.1   # the view sees the mesh


def test_options_round_trip_through_their_flags(scene_files):
    _mesh, ball = scene_files
    opts = RenderOptions.of("pixlist", face_cache="hash", cache_size=64, aov=("fragments", "depth"),
                            surface=[str(ball)], walls_where="f<=0.5", max_memory=123456789, precision="double",
                            max_steps=77)
    args = build_parser().parse_args(["render", "m.vtu", *opts.argv()])
    assert RenderOptions.from_args(args) == opts
    assert opts.aov == ("depth", "fragments") and opts.defines() == {"VF_AOV": True, "VF_SURFACE": True}
    assert RenderOptions().argv() == ["--scheduler", RenderOptions().scheduler]


def test_camera_floats_are_exact():
    cam = vfray.Camera(eye=(0.1 + 0.2, 1 / 3, -2e-310), center=(1e3 + 1e-9, 0, 0.5), up=(0, 1, 0), width=5, height=3,
                       fov=33.333333333333336)
    args = build_parser().parse_args(["render", "m.vtu", *camera_argv(cam)])
    assert list(args.eye) == list(cam.eye) and list(args.center) == list(cam.center) and args.fov == cam.fov


def test_inline_tf(tmp_path, scene_files, device_spec, capsys):
    mesh_path, _ = scene_files
    tf = {"color": [[0, 1, 0, 0], [1.5, 0, 0, 1]], "extinction": [[0, 1.0], [1.5, 3.0]]}
    out = tmp_path / "o.exr"
    assert main(["render", str(mesh_path), "--tf", json.dumps(tf), "-o", str(out), "--width", "8", "--height", "8",
                 "--device", device_spec, "--quiet"]) == 0
    assert out.is_file()
    with pytest.raises(TransferFunctionError, match=r"not valid JSON.*inline"):
        vfray.tf.load('{"color": [[0, 1, 0, 0]]')
    assert main(["render", str(mesh_path), "--tf", '{"color": 3}', "-o", str(tmp_path / "p.exr"),
                 "--device", device_spec]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--tf (inline JSON)" in err[0], err


def test_surfaces_without_a_file_have_no_command_line():
    opts = RenderOptions.of(surface=(np.zeros((3, 3)), np.array([[0, 1, 2]])))
    with pytest.raises(UsageError, match="has no command line"):
        opts.argv()
