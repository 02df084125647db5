"""One frame over several devices in one process (vfray.parallel.distribute): the test's device named twice or three
times is as many queues on one context, sharing the frame's image blocks; the image is bitwise one device's."""

import json

import meshio
import numpy as np
import pytest

import meshgen
import vfray
from vfray.cli import main
from vfray.device import open_devices
from vfray.errors import DeviceError
from vfray.output import read_exr
from vfray.parallel import distribute


@pytest.fixture(scope="module")
def lox(data_dir):
    return vfray.datasets.load("lox_post")


@pytest.mark.parametrize("sched, cache", [("tile", "hash"), ("pixlist", "none"),
                                          pytest.param("ray", "none", marks=pytest.mark.slow),
                                          pytest.param("face", "hash", marks=pytest.mark.slow)])
def test_bitwise_one_device_s_image(lox, device_spec, sched, cache):
    """LOX Post (non-convex: fragments from the post's far side) on 1, 2 and 3 queues: the same pixels, the
    same counts; the devices' shares add up to the frame."""
    cam = vfray.Camera.view(lox, "iso", 96, 80)
    one = vfray.render(lox, cam, device=device_spec, scheduler=sched, face_cache=cache)
    for n in (2, 3) if sched == "tile" else (2,):
        many = vfray.render(lox, cam, device=",".join([device_spec] * n), scheduler=sched, face_cache=cache)
        assert np.array_equal(one.rgba, many.rgba), n
        st = many.stats
        assert (st["rays"], st["cell_steps"], st["segments"], st["lost_rays"]) == \
               (one.stats["rays"], one.stats["cell_steps"], one.stats["segments"], 0)
        assert len(st["devices"]) == n and sum(d["rays"] for d in st["devices"]) == st["rays"]
        assert sum(d["cell_steps"] for d in st["devices"]) == st["cell_steps"]
        assert all(d["busy_s"] >= 0 and d["name"] for d in st["devices"])


def test_aovs_surfaces_and_bands_across_devices(device_spec, tmp_path, monkeypatch):
    """AOVs and a surface in the volume, and frames cut into bands (a budget with room for about 20 rows a
    band, each device's share of it): the files of two queues equal one's, byte for byte in the image."""
    import trimesh

    pts, tets = meshgen.grid_mesh(5, 5, 5)
    meshio.write(str(tmp_path / "m.vtu"), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": pts[:, 0] + pts[:, 2]}))
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.2)
    ball.apply_translation((0.5, 0.5, 0.5))
    ball.export(tmp_path / "ball.stl")
    out = {}

    def render(name, spec, *extra):
        assert main(["render", str(tmp_path / "m.vtu"), "--width", "70", "--height", "90", "--aov",
                     "depth,steps,fragments", "--surface", str(tmp_path / "ball.stl"), "-o",
                     str(tmp_path / f"{name}.exr"), "--stats", str(tmp_path / f"{name}.json"), "--device", spec,
                     "--quiet", *extra]) == 0
        out[name] = json.loads((tmp_path / f"{name}.json").read_text())

    render("whole", device_spec)
    from vfray import blocks

    monkeypatch.setattr(blocks.Budget, "available", property(lambda b: 70 * 20 * 400 // b.workers))
    render("one", device_spec)
    render("two", f"{device_spec},{device_spec}")
    assert out["whole"]["bands"] == 1 and out["one"]["bands"] > 1 and out["two"]["bands"] > 1
    assert np.array_equal(read_exr(tmp_path / "whole.exr"), read_exr(tmp_path / "one.exr"))
    assert np.array_equal(read_exr(tmp_path / "one.exr"), read_exr(tmp_path / "two.exr"))
    import OpenEXR

    with OpenEXR.File(str(tmp_path / "one.exr")) as a, OpenEXR.File(str(tmp_path / "two.exr")) as b:
        for ch in ("Z", "steps", "fragments"):
            assert np.array_equal(a.channels()[ch].pixels, b.channels()[ch].pixels), ch
    assert out["two"]["rays"] == out["one"]["rays"] and len(out["two"]["devices"]) == 2


def test_blocks_cover_the_frame_once():
    for h in (1, 15, 16, 17, 100, 1000, 4096):
        for n in (1, 2, 3, 8):
            blocks = distribute.blocks_of(h, n)
            rows = np.concatenate([np.arange(r, r + k) for r, k in blocks])
            assert np.array_equal(rows, np.arange(h)), (h, n)
            assert all(r % 16 == 0 for r, _ in blocks) and all(k % 16 == 0 for _, k in blocks[:-1])


def test_device_lists(device_spec):
    """A SPEC named twice is another queue on the same context; `all` stands alone; an empty SPEC is one
    line naming the list."""
    a, b = open_devices(f"{device_spec},{device_spec}")
    assert a.context is b.context and a.queue is not b.queue and a.device.int_ptr == b.device.int_ptr
    assert len(open_devices("all")) >= 1
    with pytest.raises(DeviceError, match=r"empty SPEC in the device list"):
        open_devices(f"{device_spec},,{device_spec}")
    with pytest.raises(DeviceError, match=r"'all' stands alone"):
        open_devices(f"all,{device_spec}")
    pts, tets = meshgen.grid_mesh(2, 2, 2)
    r = vfray.Renderer(vfray.Mesh.from_arrays(pts, tets, pts[:, 0]), f"{device_spec},{device_spec}")
    assert len(r.pipelines) == 2 and r.pipelines[0].device_mesh is r.pipelines[1].device_mesh   # uploaded once


def test_device_threads_leave_no_kernels_behind(device_spec):
    """A device thread's cl.Kernel objects (per thread: their arguments are set, then enqueued) go with it: kept,
    their last arguments would hold each frame's buffers, frame after frame."""
    import threading

    from vfray import kernels

    pts, tets = meshgen.grid_mesh(3, 3, 3)
    r = vfray.Renderer(vfray.Mesh.from_arrays(pts, tets, pts[:, 0]), f"{device_spec},{device_spec}")
    cam = vfray.Camera.view(r.tet_mesh, "iso", 24, 40)
    for _ in range(3):
        r.render(cam)
    alive = {t.ident for t in threading.enumerate()}
    held = [k for prog in kernels._PROGRAMS.values() for k in prog._vfray_kernels]
    assert all(ident in alive for _name, ident in held)
