"""pixlist's host scan (seed §5.2): the row spans are the per-pixel edge test, bands list the frame's pairs,
and the slack keeps every ray the device takes while rejecting few."""

import numpy as np
import pytest

import meshgen
from helpers import hex_block
from vfray.camera import Camera
from vfray.mesh import from_arrays
from vfray.pipeline import render_prepared as render
from vfray.readers.cells import split_hexahedra
from vfray.schedulers import pixlist

W, H = 40, 36


def _faces(rng, n=50):
    """N random triangles in front of the cameras below, a few with an edge along the image rows (equal y and z:
    the edge's coefficient along the row is exactly 0) and a few tiny ones."""
    P = rng.uniform(-1, 1, (n, 3, 3)) * [1.0, 1.0, 0.3]
    P[:6, 1, 1:] = P[:6, 0, 1:]                      # edge 0 -> 1 parallel to the rows
    P[6:10] = P[6:10, :1] + 0.02 * (P[6:10] - P[6:10, :1])
    return P


def _cameras():
    return [Camera(eye=(0.0, 0.0, 4.0), center=(0, 0, 0), up=(0, 1, 0), width=W, height=H, ortho=1.1),
            Camera(eye=(0.3, -0.2, 4.0), center=(0, 0, 0), up=(0, 1, 0), width=W, height=H, fov=50.0)]


@pytest.mark.parametrize("cam", _cameras(), ids=["ortho", "perspective"])
def test_row_spans_are_the_per_pixel_edge_test(cam, monkeypatch):
    """Every box pixel where the three conservative edge functions (edge_coefficients) are >= 0 is listed, once,
    and no other; chunking the faces (small CHUNK_PIXELS, CHUNK_ROWS) changes nothing."""
    rng = np.random.default_rng(5)
    P = _faces(rng)
    cs = cam.device_struct()
    lo = rng.integers(0, W // 2, (len(P), 2))
    bbox = np.concatenate([lo, lo + rng.integers(0, W // 2 + 1, (len(P), 2))], 1).astype(np.int32)
    bbox[:3] = [0, 0, W, H]
    face_count = np.ones(len(P), np.int32)
    face_count[[11, 20]] = 0
    box = bbox.astype(np.int64)
    coef = pixlist.edge_coefficients(cs, P, box)
    if not cam.perspective:
        assert np.all(coef[:6, 0, 1] == 0), "no edge along the rows: the parallel case is untested"
    want = set()
    for f in np.flatnonzero(face_count):
        jj, ii = np.mgrid[box[f, 1]:box[f, 3], box[f, 0]:box[f, 2]]
        ok = np.all(coef[f, :, 0, None, None] + coef[f, :, 1, None, None] * ii + coef[f, :, 2, None, None] * jj >= 0, 0)
        want |= {(int(f), int(p)) for p in (jj * W + ii)[ok]}
    for chunk_pixels, chunk_rows in ((1 << 18, 1 << 14), (300, 1 << 14), (1 << 18, 7), (1, 1)):
        monkeypatch.setattr(pixlist, "CHUNK_PIXELS", chunk_pixels)
        monkeypatch.setattr(pixlist, "CHUNK_ROWS", chunk_rows)
        pairs = np.concatenate(list(pixlist.host_visible_sets(cs, P, bbox, face_count)))
        assert pairs.dtype == np.int32 and pairs.shape[1] == 2
        assert np.all(np.diff(pairs[:, 0]) >= 0), "pairs out of face order"
        assert len(pairs) == len(want) and set(map(tuple, pairs.tolist())) == want, (chunk_pixels, chunk_rows)
    assert len(want) > 200


@pytest.mark.parametrize("cam", _cameras(), ids=["ortho", "perspective"])
def test_a_band_lists_its_rows_of_the_frame(cam):
    """A band view (rows row0 .. row0 + rows) lists the frame's pairs of those rows, its pixels band-relative:
    its rays are the frame's (cam_ray), so is each edge test."""
    rng = np.random.default_rng(9)
    P = _faces(rng)
    full = np.tile(np.array([0, 0, W, H], np.int32), (len(P), 1))
    frame = np.concatenate(list(pixlist.host_visible_sets(cam.device_struct(), P, full, np.ones(len(P)))))
    row0, rows = 13, 11
    band = np.tile(np.array([0, 0, W, rows], np.int32), (len(P), 1))
    got = np.concatenate(list(pixlist.host_visible_sets(cam.band(row0, rows).device_struct(), P, band,
                                                        np.ones(len(P)))))
    inside = (frame[:, 1] >= row0 * W) & (frame[:, 1] < (row0 + rows) * W)
    assert np.array_equal(got, frame[inside] - [0, row0 * W])
    assert inside.sum() > 50


def _lattice_mesh(n=6):
    """The n^3 lattice {1/2n, 3/2n, ..}^3 split into tets: with the cameras below vertices lie on pixel
    centres and edges along pixel rows and columns, the cases where rounding decides."""
    pts, tets = meshgen.random_delaunay(np.random.default_rng(8132), n ** 3, corners=False, jitter=0.0)
    return from_arrays(pts, tets, pts[:, 0] + pts[:, 2])


@pytest.mark.parametrize("view", ["ortho", "ortho-oblique", "perspective"])
def test_the_device_takes_no_ray_the_host_left_out(dev, view):
    """The slack bounds the device's float32 rounding of the edge functions: with rays through vertices and
    along edges no ray is lost (`untraced`) and the image is the device-built lists' (`ray`), bitwise."""
    mesh = _lattice_mesh()
    lo, hi = mesh.bounds
    c = 0.5 * (lo + hi)
    if view == "ortho":      # pixels of 1/48, centred: every vertex on a pixel centre
        cam = Camera(eye=c + [0, 0, 5], center=c, up=(0, 1, 0), width=49, height=49, ortho=49 / 96)
    elif view == "ortho-oblique":
        cam = Camera(eye=(0.14, -0.84, 0.11), center=c, up=(0, -0.85, 0.43), width=33, height=21, ortho=0.75)
    else:
        cam = Camera(eye=c + [0.9, 1.3, 3.1], center=c, up=(0, 0, 1), width=48, height=40, fov=40)
    tf = {"color": [[0, 1, 1, 1]], "extinction": [[0, 1.0]]}
    got = render(mesh, cam, tf, "pixlist", dev)
    ref = render(mesh, cam, tf, "ray", dev)
    assert got.stats["lost_rays"] == 0, got.stats["lost_detail"]
    assert np.array_equal(got.image, ref.image, equal_nan=True)
    assert got.stats["rays"] == ref.stats["rays"] > 150


@pytest.mark.parametrize("fov, dist, share", [(None, 1.5, 0.04), (30.0, 2.0, 0.04), (4.0, 14.0, 0.2)])
def test_the_device_rejects_few_listed_rays(dev, fov, dist, share):
    """Small boundary faces (a 12^3 hex block, about six rays a face): the rays the host lists and the device
    rejects stay a small SHARE of those it takes, ortho and perspective, telephoto too: the slack is of the size
    of |q| times the vertices' distance from the box's rays, so its band around an edge is a small fraction of a
    pixel however far the eye (a slack of the size of |q|^2 is not: its band grows with the eye's distance over
    the face's size)."""
    pts, hexes = hex_block(12, 12, 12, seed=3)
    mesh = from_arrays(pts, split_hexahedra(hexes), pts[:, 0])
    lo, hi = mesh.bounds
    c, R = 0.5 * (lo + hi), float(np.linalg.norm(hi - lo))
    eye = c + dist * R * np.array([1.1, 1.7, 2.3]) / np.linalg.norm([1.1, 1.7, 2.3])
    cam = Camera(eye=eye, center=c, up=(0, 0, 1), width=96, height=96,
                 **(dict(ortho=0.5 * R) if fov is None else dict(fov=fov)))
    res = render(mesh, cam, {"color": [[0, 1, 1, 1]], "extinction": [[0, 1.0]]}, "pixlist", dev)
    assert res.stats["lost_rays"] == 0 and res.stats["rays"] > 4000
    assert res.stats["lost_detail"]["rejected"] <= share * res.stats["rays"], res.stats["lost_detail"]
