"""Issue 10, exact at the extremes: positions centred in float64 before the float32 cast, the warning
where float32 cannot hold the cells, and the image of an offset mesh against the float64 reference."""

import meshio
import numpy as np
import pytest

import meshgen
import reference
from helpers import TOL
from vfray.camera import Camera
from vfray.cli import main
from vfray.mesh import MIN_EDGE_RATIO, from_arrays
from vfray.render import Renderer, render

TF = {"color": [[0.0, 0.2, 0.4, 1.0], [1.0, 1.0, 0.6, 0.1]], "extinction": [[0.0, 0.5], [1.0, 3.0]]}


def _grid(offset, size):
    pts, tets = meshgen.grid_mesh(4, 3, 3)
    p = pts * size + offset
    return p, tets, pts[:, 0] + 0.5 * pts[:, 1] * pts[:, 2]  # the field in the unit grid's coordinates


@pytest.mark.parametrize("offset", [1e4, -3e4])
def test_offset_mesh_keeps_its_cells(dev, offset):
    """A unit grid of 0.25 x 0.33 cells moved 1e4 sizes from the origin: float32 keeps 1e-3 there, so
    rounding before centring (as until issue 10) moved every vertex by up to 5e-4 of the mesh; centred
    in float64 first, the device holds exactly the positions of the same grid at the origin, and the
    image equals the float64 reference of those positions to TOL (and the origin's image bitwise)."""
    p0, tets, s = _grid(0.0, 1.0)
    p1, _, _ = _grid(offset, 1.0)
    m0, m1 = from_arrays(p0, tets, s), from_arrays(p1, tets, s)
    assert m1.positions.dtype == np.float64 and np.array_equal(m1.positions, p1)
    np.testing.assert_array_equal(m1.centred, m0.centred)
    # what rounding first would have held: far from the grid's own positions
    rounded_first = (p1.astype(np.float32).astype(np.float64) - m1.shift).astype(np.float32)
    assert np.abs(rounded_first - m0.centred).max() > 1e-4
    cams = [Camera(eye=c + np.array([0.3, -0.4, 2.5]), center=c, up=(0, 1, 0), width=12, height=10, ortho=0.8)
            for c in (m0.shift, m1.shift)]
    img0 = render(m0, cams[0], TF, "tile", dev).image
    img1 = render(m1, cams[1], TF, "tile", dev).image
    assert np.array_equal(img0, img1)
    f, r, u = cams[1].frame()
    ref = reference.render_reference(m1.centred.astype(np.float64), tets, s, TF,
                                     eye=cams[1].eye - m1.shift, center=cams[1].center - m1.shift, up=u,
                                     width=12, height=10, ortho_half_height=0.8)
    err = float(np.abs(img1 - ref).max())
    assert err <= TOL, f"offset {offset:g}: {err:.3g} from the float64 reference"


def test_renderer_uploads_the_centred_positions(dev):
    """The device's points are TetMesh.centred (no second rounding in the renderer)."""
    import pyopencl as cl

    p, tets, s = _grid(12345.678, 1e-3)
    mesh = from_arrays(p, tets, s)
    r = Renderer(mesh, dev)
    got = np.empty((len(mesh.points), 4), np.float32)
    cl.enqueue_copy(r.queue, got, r.device_mesh.points)
    r.queue.finish()
    np.testing.assert_array_equal(got[:, :3], mesh.centred)
    np.testing.assert_array_equal(r.device_mesh.shift, mesh.shift)


def test_small_cells_in_a_big_domain_warn(tmp_path, capsys, device_spec):
    """A 10 m domain with 1 um wall cells (edge ratio 1e-7 of the 5 m extent, below 2^-16): one warning line
    naming the ratio; a 1 mm cell in the same domain (2e-4) gets none."""
    pts, tets = meshgen.grid_mesh(2, 2, 2)
    for wall, warn in ((1e-6, True), (1e-3, False)):
        p = pts * [10.0, 10.0, 10.0]
        p[pts[:, 0] == 0.5, 0] = wall  # the middle layer pulled to the wall: cells `wall` thick
        mesh = from_arrays(p, tets, pts[:, 0])
        ratio = mesh.counts["min_edge_ratio"]
        assert ratio == pytest.approx(wall / 5.0, rel=1e-3)
        assert (ratio < MIN_EDGE_RATIO) == warn and len(mesh.warnings) == int(warn)
        if warn:
            assert "\n" not in mesh.warnings[0] and f"{ratio:.2g}" in mesh.warnings[0]
        path = tmp_path / f"wall{wall:g}.vtu"
        meshio.write(str(path), meshio.Mesh(p, [("tetra", tets)], point_data={"f": pts[:, 0]}))
        code = main(["render", str(path), "-o", str(tmp_path / "o.exr"), "--width", "8", "--height", "8",
                     "--device", device_spec, "--quiet"])
        err = capsys.readouterr().err
        assert code == 0, err
        lines = [ln for ln in err.splitlines() if "float32 positions cannot hold" in ln]
        assert len(lines) == int(warn), err
