"""The paper's datasets (and stand-ins): every scheduler x cache gives the same image, and it matches the reference."""

import numpy as np
import pytest

import reference
from helpers import TOL, assert_image_close, configs
from vfray import tf as tfmod
from vfray.camera import Camera
from vfray.mesh import load_tet_mesh
from vfray.pipeline import render_prepared as render

DATASETS = {
    "bluntfin": ("blunt_fin/bluntfinxyz.bin", dict(q="blunt_fin/bluntfinq.bin"), "density"),
    "loxpost": ("lox_post/postxyz.bin", dict(q="lox_post/postq.bin"), "velocity_magnitude"),
    "combustor": ("combustor/combxyz.bin", dict(q="combustor/combq.bin"), "density"),
    "slac": ("slac_pillbox/Pillbox3TenDSlice.ncdf", dict(mode="slac_pillbox/omega3p.l0.m0000.1.3138186e+09.mod"),
             "efield_magnitude"),
}


@pytest.fixture(scope="module", params=sorted(DATASETS))
def dataset(request, data_dir):
    path, kw, scalar = DATASETS[request.param]
    kw = {k: str(data_dir / v) for k, v in kw.items()}
    mesh = load_tet_mesh(str(data_dir / path), scalar=scalar, **kw)
    lo, hi = mesh.bounds
    # extinction scaled to the thinnest extent, so the views below are neither empty nor opaque
    tf = tfmod.cool_warm_percentiles(mesh.scalar_range, 2.0 * float(np.min(hi - lo)), mesh.points[:, 3])
    return request.param, mesh, tf


def _views(mesh, w, h):
    lo, hi = mesh.bounds
    c = 0.5 * (lo + hi)
    d = float(np.linalg.norm(hi - lo))
    # orthographic along the thinnest extent, zoomed on the middle (the SLAC wedge is 13:1),
    # and a perspective side view of the whole mesh
    ext = hi - lo
    ax, mid = np.argsort(ext)[:2]
    eye = c.copy()
    eye[ax] += d
    peye = c + 0.8 * d * np.eye(3)[ax] + 0.25 * d * np.eye(3)[mid] + 0.1 * d * np.eye(3)[3 - ax - mid]
    fov = float(np.degrees(2 * np.arctan(0.4 * ext[mid] / np.linalg.norm(peye - c))))
    return [Camera(eye=eye, center=c, up=np.eye(3)[mid], width=w, height=h, ortho=0.35 * float(ext[mid])),
            Camera(eye=peye, center=c, up=np.eye(3)[mid], width=w, height=h, fov=fov)]


def test_dataset_against_reference(dev, dataset, tmp_path):
    """A coarse image of the real mesh against the brute-force float64 reference of the device's float32
    positions (TetMesh.centred, the camera moved by the same shift: the extremes' reference, tests/test_extremes.py)."""
    name, mesh, tf = dataset
    pts = mesh.centred.astype(np.float64)
    s = mesh.points[:, 3].astype(np.float64)
    for k, cam in enumerate(_views(mesh, 10, 8)):
        res = render(mesh, cam, tf, "ray", dev)
        assert res.stats["lost_rays"] == 0, res.stats["lost_detail"]
        ref = reference.render_reference(pts, mesh.tets, s, tf.to_dict(), eye=cam.eye - mesh.shift,
                                         center=cam.center - mesh.shift, up=cam.up,
                                         width=cam.width, height=cam.height, ortho_half_height=cam.ortho,
                                         fov_deg=cam.fov)
        assert ref[..., 3].max() > 0.05
        assert_image_close(res.image, ref, TOL, tmp_path, f"{name}_view{k}")


def test_dataset_every_scheduler_same_image(dev, dataset, tmp_path):
    name, mesh, tf = dataset
    for k, cam in enumerate(_views(mesh, 64, 48)):
        base = render(mesh, cam, tf, "ray", dev).image.astype(np.float64)
        for sched, cache in configs():
            res = render(mesh, cam, tf, sched, dev, face_cache=cache)
            assert res.stats["lost_rays"] == 0, (sched, cache, res.stats["lost_detail"])
            assert_image_close(res.image, base, 1e-5, tmp_path, f"{name}_view{k}_{sched}_{cache}")
