"""The Python API (vfray.api, the users-API issue): the names the README's "From Python" documents, used as
written from a fresh interpreter; images against the float64 reference; errors typed; nothing cached at module
level."""

import gc
import json
import subprocess
import sys
import textwrap
import weakref

import meshio
import numpy as np
import pytest

import meshgen
import vfray
from helpers import TOL, reference_image

TF = {"color": [[0.0, 0.2, 0.4, 1.0], [1.0, 1.0, 0.6, 0.1]], "extinction": [[0.0, 0.8], [1.0, 2.5]]}


def _grid():
    pts, tets = meshgen.grid_mesh(3, 2, 2)
    return pts, tets, pts[:, 0] + 0.5 * pts[:, 1] * pts[:, 2]


def _camera(w=14, h=11):
    return vfray.Camera(eye=(0.3 + 0.4, 0.5 - 0.3, 0.5 + 2.5), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=w,
                        height=h, ortho=0.8)


def test_the_api_from_a_fresh_interpreter(tmp_path, device_spec):
    """The README's example, run as a user would in a new process: load, from_arrays, the TF and camera
    constructors, render, save, render_to_file, a Renderer for two frames; the image is checked here against
    the float64 reference."""
    pts, tets, s = _grid()
    np.savez(tmp_path / "grid.npz", pts=pts, tets=tets, s=s)
    meshio.write(str(tmp_path / "grid.vtu"), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": s}))
    (tmp_path / "tf.json").write_text(json.dumps(TF))
    script = textwrap.dedent(f"""
        import json, sys
        import numpy as np
        import vfray
        d = np.load({str(tmp_path / "grid.npz")!r})
        mesh = vfray.load({str(tmp_path / "grid.vtu")!r}, scalar="f")
        assert mesh.points.dtype == np.float64 and mesh.points.shape == d["pts"].shape
        assert mesh.tets.dtype == np.int64 and mesh.tets.shape == d["tets"].shape
        assert mesh.scalar.dtype == np.float64 and np.array_equal(mesh.scalar, d["s"])
        arrays = vfray.Mesh.from_arrays(d["pts"], d["tets"], d["s"])
        tf = vfray.TransferFunction.from_dict(json.load(open({str(tmp_path / "tf.json")!r})))
        tf2 = vfray.TransferFunction.from_json({str(tmp_path / "tf.json")!r})
        assert tf.to_dict() == tf2.to_dict()
        cam = vfray.Camera(eye=(0.7, 0.2, 3.0), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=14, height=11, ortho=0.8)
        img = vfray.render(mesh, cam, tf, device={device_spec!r})
        img.save({str(tmp_path / "a.exr")!r}); img.save({str(tmp_path / "a.png")!r})
        stats = vfray.render_to_file({str(tmp_path / "b.exr")!r}, arrays, cam, tf, device={device_spec!r},
                                     preview={str(tmp_path / "b.png")!r}, tiles=2)
        r = vfray.Renderer(arrays, device={device_spec!r})
        one, two = r.render(cam, tf), r.render(cam, tf, scheduler="tile", sets=3)
        np.save({str(tmp_path / "a.npy")!r}, img.rgba)
        np.save({str(tmp_path / "two.npy")!r}, np.stack([one.rgba, two.rgba]))
        json.dump({{"stats": stats, "img": img.stats["scheduler"], "lost": img.stats["lost_rays"]}},
                  open({str(tmp_path / "out.json")!r}, "w"))
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    out = json.loads((tmp_path / "out.json").read_text())
    # the default scheduler is auto, which names the one it picked (tests/test_auto.py has its rule)
    assert out["img"] in ("auto(tile)", "auto(face)", "auto(ray)") and out["lost"] == 0
    assert out["stats"]["scheduler"] == "auto(tile[tiles=2])" and out["stats"]["lost_rays"] == 0   # tiles= picks tile
    assert out["stats"]["precision"] == "single" and out["stats"]["vfray_version"] == vfray.__version__
    ref = reference_image(vfray.Mesh.from_arrays(pts, tets, s).prepared(), _camera(), TF)
    img = np.load(tmp_path / "a.npy")
    assert img.shape == (11, 14, 4) and img.dtype == np.float32
    assert float(np.abs(img - ref).max()) <= TOL
    assert ref[..., 3].max() > 0.2
    for frame in np.load(tmp_path / "two.npy"):
        assert float(np.abs(frame - ref).max()) <= TOL
    exr = vfray.output.read_exr(tmp_path / "b.exr")
    assert float(np.abs(exr - ref).max()) <= TOL
    for name in ("a.exr", "a.png", "b.png"):
        assert (tmp_path / name).stat().st_size > 0


def test_defaults_are_the_command_lines(dev, device_spec, tmp_path):
    """render() with no camera or TF: the command line's default camera (512 x 512, the 'auto' view of the
    whole mesh), its default TF, scheduler auto (tile on a CPU for 512²); the same image `vfray render` writes."""
    from vfray.cli import main
    from vfray.output import read_exr

    pts, tets, s = _grid()
    mesh = vfray.Mesh.from_arrays(pts, tets, s)
    img = vfray.render(mesh, device=dev)
    expect = "auto(tile)" if dev.is_cpu else "auto(ray)"
    assert img.rgba.shape == (512, 512, 4) and img.stats["scheduler"] == expect
    assert img.stats["camera"] == vfray.Camera.view(mesh).describe()
    tf = vfray.TransferFunction.default(mesh)
    again = vfray.render(mesh, tf=tf, device=dev)
    assert np.array_equal(img.rgba, again.rgba)
    meshio.write(str(tmp_path / "grid.vtu"), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": s}))
    assert main(["render", str(tmp_path / "grid.vtu"), "-o", str(tmp_path / "cli.exr"), "--device", device_spec,
                 "--quiet"]) == 0
    assert np.array_equal(read_exr(tmp_path / "cli.exr"), img.rgba)


def test_a_meshio_mesh_and_a_png_for_jupyter(dev):
    pts, tets, s = _grid()
    mesh = vfray.load(meshio.Mesh(pts, [("tetra", tets)], point_data={"f": s}), scalar="f")
    assert np.array_equal(mesh.scalar, s)
    img = vfray.render(mesh, _camera(), TF, device=dev)
    png = img._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 60


@pytest.mark.parametrize("call, match", [
    (lambda m, d: vfray.render(m, _camera(), TF, device=d, tilez=4), "unknown option tilez"),
    (lambda m, d: vfray.render(m, _camera(), TF, device=d, scheduler="warp"), "unknown scheduler"),
    (lambda m, d: vfray.render(m, _camera(), TF, device=d, precision="quad"), "single or double"),
    (lambda m, d: vfray.render(m, _camera(), TF, device=d, max_memory="lots"), "--max-memory"),
    (lambda m, d: vfray.render(m, "front", TF, device=d), "camera must be a vfray.Camera"),
    (lambda m, d: vfray.render(np.zeros((3, 3)), _camera(), TF, device=d), "expected a vfray.Mesh"),
    (lambda m, d: vfray.Mesh.from_arrays(np.zeros((4, 2)), [[0, 1, 2, 3]]), "points must have shape"),
    (lambda m, d: vfray.render(m, _camera(), {"color": []}, device=d), "color"),
])
def test_errors_are_typed_and_name_the_problem(dev, call, match):
    pts, tets, s = _grid()
    mesh = vfray.Mesh.from_arrays(pts, tets, s)
    with pytest.raises(vfray.VfrayError, match=match) as e:
        call(mesh, dev)
    assert "\n" not in str(e.value)


def test_no_module_level_cache_keeps_meshes_alive(dev):
    """Three meshes rendered (with the library and with the prepared-mesh helper the tests use) and dropped:
    nothing keeps them, their pipelines, or the objects holding their device buffers (the uploaded mesh, the
    frame-buffer pool; an OpenCL buffer is released with its last reference)."""
    from vfray.pipeline import pipeline_for, render_prepared

    refs = []
    for k in range(3):
        pts, tets, s = _grid()
        mesh = vfray.Mesh.from_arrays(pts * (1 + k), tets, s)
        vfray.render(mesh, _camera(), TF, device=dev)
        tm = mesh.prepared()
        render_prepared(tm, _camera(), TF, "tile", dev)
        pipe = pipeline_for(tm, dev)
        refs += [weakref.ref(x) for x in (mesh, tm, pipe, pipe.device_mesh, pipe.pool)]
        del mesh, tm, pipe
    gc.collect()
    alive = [r() for r in refs if r() is not None]
    assert not alive, f"{len(alive)} of {len(refs)} objects still alive: {[type(a).__name__ for a in alive]}"


def test_vector_component_renders_as_that_array(dev):
    """'NAME:K' renders exactly what the component given as a scalar renders (bitwise: the same pipeline)."""
    import meshio

    pts, tets = meshgen.grid_mesh(2, 2, 2)
    vel = np.stack([pts[:, 0], pts[:, 1] * pts[:, 2], 1 - pts[:, 2]], 1)
    m = meshio.Mesh(pts, [("tetra", tets)], point_data={"velocity": vel})
    a = vfray.render(vfray.load(m, scalar="velocity:1"), _camera(), device=dev)
    b = vfray.render(vfray.Mesh.from_arrays(pts, tets, vel[:, 1]), _camera(), device=dev)
    assert a.rgba.any() and np.array_equal(a.rgba, b.rgba)


@pytest.mark.parametrize("code, old, new", [
    ("import vfray.surface", "vfray.surface", "vfray.walls"),
    ("import vfray.geometry", "vfray.geometry", "vfray.surfaces"),
    ("from vfray.mesh import Mesh", "vfray.mesh.Mesh", "vfray.readers.MeshData"),
    ("from vfray.readers import Mesh", "vfray.readers.Mesh", "vfray.readers.MeshData"),
    ("import vfray.tf; vfray.tf.default((0, 1), 1.0)", "vfray.tf.default", "vfray.tf.cool_warm_percentiles"),
])
def test_moved_names_warn_and_still_work(code, old, new):
    """Public names that moved keep working for one release, with a DeprecationWarning naming the new place."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code], capture_output=True, text=True)
    assert r.returncode != 0 and f"{old} is now {new}" in r.stderr, r.stderr
    r = subprocess.run([sys.executable, "-W", "ignore::DeprecationWarning", "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
