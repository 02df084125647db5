"""Bad input and limits end in a clear error or a correct image."""

import json

import meshio
import numpy as np
import pytest

import meshgen
import reference
from helpers import TOL, assert_image_close, hex_block
from vfray import tf as tfmod
from vfray.camera import Camera
from vfray.cli import main
from vfray.errors import BuildError, DeviceError, InputError, TransferFunctionError
from vfray.kernels import build
from vfray.mesh import from_arrays, load_tet_mesh
from vfray.pipeline import Pipeline
from vfray.pipeline import render_prepared as render


def test_kernel_build_failure_carries_the_log(tmp_path, dev):
    src = tmp_path / "broken.cl"
    src.write_text('#include "vf_camera.h"\n__kernel void k(__global int *x) { x[0] = undefined_symbol; }\n')
    with pytest.raises(BuildError) as e:
        build(dev.context, src)
    assert "broken.cl" in str(e.value) and "undefined_symbol" in str(e.value)


class _Tiny:
    """A device that reports too little memory (the mesh check must refuse before allocating)."""

    def __init__(self, dev, mem):
        self._dev, self.global_mem_bytes, self.max_alloc_bytes = dev, mem, mem

    def __getattr__(self, k):
        return getattr(self._dev, k)


def test_device_memory_too_small(dev):
    pts, tets = meshgen.grid_mesh(3, 3, 3)
    mesh = from_arrays(pts, tets, pts[:, 0])
    with pytest.raises(DeviceError, match=r"mesh needs \d+ bytes of device memory, the device has 1000"):
        Pipeline(mesh, _Tiny(dev, 1000))


@pytest.mark.parametrize("data,needle", [
    ("{", "not valid JSON"),
    (json.dumps({"color": [[0, 1, 0, 0]]}), "no 'extinction'"),
    (json.dumps({"color": [[1, 1, 0, 0], [0, 0, 1, 0]], "extinction": [[0, 1]]}), "'color' entry 1 is out of order"),
    (json.dumps({"color": [[0, 1, 0, 0]], "extinction": [[0, -1]]}), "'extinction' entry 0 is negative"),
    ('{"color": [[0, 1, 0, 0]], "extinction": [[0, NaN]]}', "'extinction' entry 0 is not finite"),
    (json.dumps({"color": [[0, 1, 0]], "extinction": [[0, 1]]}), "'color' entry 0 must have 4 numbers"),
    (json.dumps({"color": [[0, "red", 0, 0]], "extinction": [[0, 1]]}), "'color' entry 0 is not numeric"),
    (json.dumps({"color": [], "extinction": [[0, 1]]}), "'color' must be a non-empty list"),
    (json.dumps([1, 2]), "must be a JSON object"),
])
def test_tf_errors_name_the_entry(tmp_path, data, needle):
    p = tmp_path / "tf.json"
    p.write_text(data)
    with pytest.raises(TransferFunctionError, match=None) as e:
        tfmod.load(p)
    assert needle in str(e.value) and str(p) in str(e.value)


def test_inverted_tets_are_reoriented_image_unchanged(dev, tmp_path):
    rng = np.random.default_rng(5)
    pts, tets = meshgen.random_delaunay(rng, 40)
    s = pts[:, 0] + pts[:, 2]
    flipped = tets.copy()
    flip = rng.random(len(tets)) < 0.5
    flipped[flip] = flipped[flip][:, [1, 0, 2, 3]]
    tf = {"color": [[0, 1, 0, 0], [2, 0, 0, 1]], "extinction": [[0, 1], [2, 4]]}
    cam = Camera(eye=(2, 1.5, 3), center=(0.5, 0.5, 0.5), up=(0, 1, 0), width=16, height=12, ortho=0.9)
    a = render(from_arrays(pts, tets, s), cam, tf, "ray", dev)
    m = from_arrays(pts, flipped, s)
    b = render(m, cam, tf, "ray", dev)
    assert m.counts["inverted_fixed"] == int(flip.sum()) > 0
    assert b.stats["lost_rays"] == 0
    assert_image_close(b.image, a.image.astype(np.float64), 1e-6, tmp_path, "inverted")


def test_hex_mesh_renders_without_cracks(tmp_path, dev):
    """A hexahedral mesh, split conformingly at load, against the reference of the same tets: no lost ray."""
    pts, hexes = hex_block(3, 3, 2, seed=1)
    path = tmp_path / "hex.vtu"
    meshio.write_points_cells(str(path), pts, [("hexahedron", hexes)],
                              point_data={"T": pts[:, 0] + pts[:, 1] * pts[:, 2]})
    mesh = load_tet_mesh(str(path), scalar="T")
    lo, hi = mesh.bounds
    c = 0.5 * (lo + hi)
    tf = {"color": [[float(mesh.scalar_range[0]), 1, 1, 0], [float(mesh.scalar_range[1]), 0, 0.5, 1]],
          "extinction": [[float(mesh.scalar_range[0]), 0.5], [float(mesh.scalar_range[1]), 3.0]]}
    for eye in (c + [0, 0, 5], c + [3, 2, 4], c + [5, 0.001, 0]):
        cam = Camera(eye=eye, center=c, up=(0, 1, 0), width=20, height=16, ortho=0.7 * float(np.max(hi - lo)))
        res = render(mesh, cam, tf, "ray", dev)
        assert res.stats["lost_rays"] == 0 and res.stats["max_depth_complexity"] == 1
        ref = reference.render_reference(mesh.points[:, :3].astype(float), mesh.tets, mesh.points[:, 3].astype(float),
                                         tf, eye=cam.eye, center=cam.center, up=cam.up, width=20, height=16,
                                         ortho_half_height=cam.ortho)
        assert_image_close(res.image, ref, TOL, tmp_path, "hex")


def test_debug_shows_traceback(tmp_path, capsys, device_spec):
    args = ["render", str(tmp_path / "missing.vtu"), "-o", str(tmp_path / "x.exr"), "--device", device_spec]
    with pytest.raises(InputError, match=r"^file not found \(.*missing\.vtu\)$"):  # raised, not printed
        main(["--debug", *args])
    code = main(args)
    err = capsys.readouterr().err
    assert code == 1 and "missing.vtu" in err and "Traceback" not in err
