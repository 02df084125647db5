"""AOVs (the users-API issue): depth, steps and fragments, only when asked; checked against the analytic
depth of a box's face and the float64 reference's segments; their EXR channels (Z FLOAT, steps and
fragments UINT)."""

import meshio
import numpy as np
import OpenEXR
import pytest

import meshgen
import reference
import vfray
from vfray.cli import main

FAINT = {"color": [[0.0, 1.0, 0.8, 0.5]], "extinction": [[0.0, 0.05]]}   # no ray reaches the early stop


def _box():
    pts, tets = meshgen.grid_mesh(3, 3, 3)
    return vfray.Mesh.from_arrays(pts, tets, pts[:, 0])


def test_depth_is_the_distance_to_the_first_entry(dev):
    """The unit cube seen from z = 3: orthographic depth is 2 (from the eye's plane) on every covered pixel;
    perspective depth is 2 / |d_z| along each pixel's ray; +inf where no ray enters; one fragment a ray."""
    mesh = _box()
    kw = dict(eye=(0.5, 0.5, 3.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=16, height=12)
    for cam in (vfray.Camera(**kw, ortho=0.7), vfray.Camera(**kw, fov=40)):
        img = vfray.render(mesh, cam, FAINT, device=dev, aov=("depth", "fragments"))
        assert img.aov == ("depth", "fragments") and img.steps is None
        hit = img.rgba[..., 3] > 0
        assert hit.any() and (~hit).any()
        np.testing.assert_array_equal(img.fragments, hit.astype(np.uint32))
        assert np.all(np.isinf(img.depth[~hit]))
        if cam.ortho is not None:
            expect = np.full(hit.shape, 2.0)
        else:
            _, dirs, _ = reference.camera_rays(cam.eye, cam.center, cam.up, cam.width, cam.height, fov_deg=cam.fov)
            expect = 2.0 / -dirs[..., 2]
        np.testing.assert_allclose(img.depth[hit], expect[hit], rtol=1e-6)


@pytest.mark.parametrize("name,cache", [("tile", "none"), ("ray", "hash")])
def test_steps_and_fragments_match_the_reference(dev, name, cache):
    """A block with a through-hole from an oblique eye (rays enter twice): fragments are the reference's
    disjoint runs of segments along each ray, steps its number of segments (the tets crossed)."""
    pts, tets = meshgen.block_with_hole(n=3, nz=2)
    mesh = vfray.Mesh.from_arrays(pts, tets, pts[:, 2])
    cam = vfray.Camera(eye=(1.9, 1.3, 2.7), center=(0.5, 0.5, 0.45), up=(0, 0, 1), width=15, height=13, fov=35)
    img = vfray.render(mesh, cam, FAINT, device=dev, scheduler=name, face_cache=cache,
                       aov=("steps", "fragments", "depth"))
    tm = mesh.prepared()
    origins, dirs, tmin = reference.camera_rays(cam.eye - tm.shift, cam.center - tm.shift, cam.up, cam.width,
                                                cam.height, fov_deg=cam.fov)
    steps, runs = np.zeros(img.steps.shape, int), np.zeros(img.steps.shape, int)
    for j in range(cam.height):
        for i in range(cam.width):
            t_in, t_out, _, _ = reference.ray_segments(tm.centred.astype(np.float64), tm.tets, tm.values,
                                                       origins[j, i], dirs[j, i], tmin)
            steps[j, i] = len(t_in)
            runs[j, i] = int(np.sum(t_in[1:] > t_out[:-1] + 1e-9)) + 1 if len(t_in) else 0
    assert (runs == 2).any(), "no ray enters twice: the view misses the hole"
    np.testing.assert_array_equal(img.fragments, runs)
    np.testing.assert_array_equal(img.steps, steps)


def test_aov_channels_in_the_exr(tmp_path, dev, capsys, device_spec):
    """render_to_file and Image.save write Z as FLOAT and steps, fragments as UINT, equal to the arrays; the
    command line's --aov does the same; an unknown AOV is a usage error before anything is read."""
    mesh = _box()
    cam = vfray.Camera(eye=(0.5, 0.5, 3.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=16, height=12, ortho=0.7)
    img = vfray.render(mesh, cam, FAINT, device=dev, aov=("depth", "steps", "fragments"))
    stats = vfray.render_to_file(tmp_path / "a.exr", mesh, cam, FAINT, device=dev, aov="depth,steps,fragments")
    img.save(tmp_path / "b.exr")
    for name in ("a.exr", "b.exr"):
        with OpenEXR.File(str(tmp_path / name)) as f:
            ch = f.channels()
            assert sorted(ch) == ["RGBA", "Z", "fragments", "steps"]
            assert ch["Z"].pixels.dtype == np.float32 and ch["steps"].pixels.dtype == np.uint32
            np.testing.assert_array_equal(ch["Z"].pixels, img.depth.astype(np.float32))
            np.testing.assert_array_equal(ch["steps"].pixels, img.steps)
            np.testing.assert_array_equal(ch["fragments"].pixels, img.fragments)
            np.testing.assert_array_equal(ch["RGBA"].pixels, img.rgba)
            assert f.header()["vfray_aov"] == "depth,steps,fragments"
    assert stats["lost_rays"] == 0
    pts, tets = meshgen.grid_mesh(1, 1, 1)
    path = tmp_path / "m.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": pts[:, 0]}))
    base = ["render", str(path), "--width", "8", "--height", "8", "--device", device_spec, "--quiet"]
    assert main(base + ["-o", str(tmp_path / "c.exr"), "--aov", "fragments"]) == 0
    with OpenEXR.File(str(tmp_path / "c.exr")) as f:
        assert sorted(f.channels()) == ["RGBA", "fragments"]
    capsys.readouterr()
    assert main(base + ["-o", str(tmp_path / "d.exr"), "--aov", "depth,normals"]) == 2
    err = capsys.readouterr().err
    assert "unknown AOV normals" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "d.exr").exists()


def test_image_bytes_are_its_files(tmp_path, device_spec):
    """Image.to_bytes: the EXR (RGBA and the AOVs) and PNG that Image.save writes, made in memory."""
    pts, tets = meshgen.block_with_hole(3, 1)
    mesh = vfray.Mesh.from_arrays(pts, tets, pts[:, 0])
    img = vfray.render(mesh, vfray.Camera.view(mesh, "iso", 24, 16), device=device_spec, aov="depth,steps")
    for kind in ("exr", "png"):
        img.save(tmp_path / f"a.{kind}")
        assert img.to_bytes(kind) == (tmp_path / f"a.{kind}").read_bytes(), kind
    with pytest.raises(vfray.UsageError, match="EXR or a PNG"):
        img.to_bytes("tiff")
