"""`vfray compare`: the study harness on a tiny generated mesh — outputs, fields, tables, CSV,
interruption and resume."""

import csv
import json

import meshio
import numpy as np
import pytest

import meshgen
from vfray import datasets
from vfray.errors import InputError, UsageError
from vfray.schedulers import distributors
from vfray.study import command as compare
from vfray.study import measuring, results

META_KEYS = {"date", "device", "host_cpu", "packages", "sizes", "schedulers", "repeat", "baseline_method",
             "load_average_start", "load_average_end"}
DEVICE_KEYS = {"name", "platform", "platform_version", "device_version", "driver_version", "compute_units"}
RECORD_KEYS = {"dataset", "size", "label", "scheduler", "cache", "units", "compute_units", "repeat", "build_s",
               "traverse_median_s", "traverse_min_s", "traverse_max_s", "total_median_s", "total_min_s", "total_max_s",
               "rays", "cell_steps", "rays_per_s", "steps_per_s", "imbalance", "work_min", "work_mean", "work_max",
               "cache_hit_rate", "overlap", "device_mesh_bytes", "bytes_per_tet", "peak_device_bytes", "lost_rays",
               "cpu_util", "others_cpu", "contended", "work_histogram"}
TABLES = ("face vs pixlist", "Speedups over the sequential baseline", "pixlist without and with the face-buffer cache",
          "VFRay-Cell-Face vs VFRay-Cell-Tile", "Target check", "Every configuration")


@pytest.fixture(scope="module")
def tiny_mesh(tmp_path_factory):
    """A block with a through-hole (non-convex: rays enter twice) as .vtu, scalar f."""
    pts, tets = meshgen.block_with_hole(n=3, nz=2)
    s = pts[:, 0] + pts[:, 1] ** 2 + 0.5 * pts[:, 2]
    path = tmp_path_factory.mktemp("mesh") / "holey.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": s}))
    return path


def study(mesh, out, device_spec, *extra):
    """The study on MESH; the packet width is fixed to the device's (the sweep over widths is
    tests/test_schedulers.py's: here it would only build more kernels)."""
    fixed = [] if "packet=" in " ".join(map(str, extra)) else ["--param", "packet=0"]
    args = ["--datasets", "none", "--mesh", mesh, "--scalar", "f", "--repeat", "1", "--device", device_spec,
            "-o", out, "--quiet", *fixed, *extra]
    return compare.main([str(a) for a in args])


def test_full_study_on_tiny_mesh(tiny_mesh, tmp_path, device_spec):
    out = tmp_path / "study"
    assert study(tiny_mesh, out, device_spec, "--sizes", "24,32") == 0
    for name in ("results.json", "results.csv", "tables.md", "time_holey.png", "speedup.png", "imbalance.png",
                 "image_holey.exr", "image_holey.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name

    doc = json.loads((out / "results.json").read_text())
    assert META_KEYS <= set(doc["meta"]), META_KEYS - set(doc["meta"])
    assert DEVICE_KEYS <= set(doc["meta"]["device"])
    assert {"vfray", "numpy", "pyopencl"} <= set(doc["meta"]["packages"])
    assert doc["datasets"]["holey"]["tets"] == 16 * 6 and doc["datasets"]["holey"]["preprocess_s"] >= 0
    recs = doc["records"]
    main = [r for r in recs if r["units"] == "all"]
    assert len(main) == 2 * 2 * len(distributors())  # sizes x caches x schedulers
    for r in recs:
        assert RECORD_KEYS <= set(r), RECORD_KEYS - set(r)
        assert r["lost_rays"] == 0, r
        assert r["traverse_min_s"] <= r["traverse_median_s"] <= r["traverse_max_s"]
        assert r["rays"] > 0 and r["cell_steps"] > 0
        assert r["peak_device_bytes"] > r["device_mesh_bytes"] > 0
        assert (r["cache_hit_rate"] is not None) == (r["cache"] == "hash")
        assert (r["overlap"] is not None) == (r["scheduler"] == "pixlist")
        assert r["work_histogram"] is None or sum(r["work_histogram"]["counts"]) == r["work_units"]
    # every scheduler traced the same rays and cell steps
    for size in (24, 32):
        same = {(r["rays"], r["cell_steps"]) for r in main if r["size"] == size}
        assert len(same) == 1, same
    # one sequential baseline per size, on one compute unit, honestly obtained
    base = [r for r in recs if r["units"] == "1"]
    assert sorted(r["size"] for r in base) == [24, 32]
    assert all(r["compute_units"] == 1 and r["paired_compute_units"] > 1 for r in base)
    assert all(r["paired_traverse_median_s"] > 0 for r in base)
    assert doc["meta"]["baseline_method"]

    text = (out / "tables.md").read_text()
    for title in TABLES:
        assert title in text, title
    assert "| 24 × 24 |" in text and "| 32 × 32 |" in text

    (out / "tables.md").unlink()
    assert compare.main(["--tables-only", "-o", str(out)]) == 0  # remade from results.json, nothing measured
    assert (out / "tables.md").read_text() == text

    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(recs)
    assert rows[0]["device"] == doc["meta"]["device"]["name"] and rows[0]["driver_version"] and rows[0]["pyopencl"]
    for row in rows:
        float(row["traverse_median_s"]), float(row["steps_per_s"]), int(row["lost_rays"])


def test_interrupted_study_keeps_its_results_and_resumes(tiny_mesh, tmp_path, device_spec, monkeypatch):
    out = tmp_path / "study"
    real = measuring.measure
    calls = []

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(measuring, "measure", flaky)
    # a busy machine must not make --resume re-measure here
    monkeypatch.setattr(measuring, "CONTENDED_CPU", float("inf"))
    code = study(tiny_mesh, out, device_spec, "--sizes", "16", "--schedulers", "ray,face,tile", "--caches", "none",
                 "--no-baseline")
    assert code == 130
    first = json.loads((out / "results.json").read_text())["records"]
    assert [r["label"] for r in first] == ["ray", "face"]  # what finished before the interrupt
    assert "Every configuration" in (out / "tables.md").read_text()

    monkeypatch.setattr(measuring, "measure", real)
    assert study(tiny_mesh, out, device_spec, "--sizes", "16", "--schedulers", "ray,face,tile", "--caches", "none",
                 "--no-baseline", "--resume") == 0
    again = json.loads((out / "results.json").read_text())["records"]
    assert [r["label"] for r in again] == ["ray", "face", "tile"]
    assert [r["finished"] for r in again[:2]] == [r["finished"] for r in first]  # kept, not re-run


def test_resume_re_measures_contended_timings(tmp_path):
    meta = {"device": {"name": "dev", "platform": "p", "device_version": "v", "driver_version": "d"}, "host_cpu": "cpu",
            "packages": {}, "date": "now"}
    rec = {"dataset": "d", "size": 16, "label": "ray", "units": "all"}
    res = results.Results(tmp_path, dict(meta), resume=False)
    res.add(dict(rec, contended=False))
    res.add(dict(rec, label="face", contended=True))
    res.add(dict(rec, units="1", contended=False))
    res.add(dict(rec, label="face", units="1", contended=False))  # replaces the baseline of another config
    again = results.Results(tmp_path, dict(meta), resume=True)
    assert again.done() == {("d", 16, "ray", "all"), ("d", 16, "face", "1")}
    with pytest.raises(UsageError, match="measured on"):
        results.Results(tmp_path, dict(meta, device={"name": "other"}), resume=True)


def test_target_camera_is_the_issue_view():
    bounds = np.array([[-7.816, 0.0, 0.0], [14.362, 8.328, 5.724]])
    cam = datasets.camera("blunt_fin", bounds, 512)
    f, _r, u = cam.frame()
    np.testing.assert_allclose(f, [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(u, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(cam.center, bounds.mean(axis=0))
    assert cam.ortho == pytest.approx(0.5 * 22.178) and not cam.perspective
    assert (cam.width, cam.height) == (512, 512)


@pytest.mark.parametrize("key", ["lox_post", "combustor", "cube-1m"])
def test_paper_z_view_is_the_authors_and_keeps_fixed_views(key):
    bounds = np.array([[-2.0, 0.0, 1.0], [4.0, 3.0, 2.0]])
    ds = datasets.with_view(datasets.get(key), "paper-z")
    cam = ds.view.camera(bounds, 512)
    if key == "cube-1m":  # a fixed world view: the benchmark's own
        assert ds == datasets.get(key)
        return
    f, _r, u = cam.frame()
    np.testing.assert_allclose(f, [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(u, [0, 1, 0], atol=1e-12)
    assert cam.ortho == pytest.approx(3.0) and not cam.perspective  # the largest half-extent


def test_pinned_transfer_function_is_frozen():
    """The study's TF (vfray.study.pinned) by its definition, not by today's default: scalars 0..100 uniform put
    the percentiles at 1, 5, 25, 50, 75, 95, 99; colour spans [1, 99]; extinction 6/diagonal at the top."""
    from vfray.mesh import from_arrays
    from vfray.study.pinned import pinned_tf

    pts = np.array([[0, 0, 0], [3, 0, 0], [0, 4, 0], [0, 0, 12], [3, 4, 12]], float)  # diagonal 13
    tm = from_arrays(pts, np.array([[0, 1, 2, 3], [1, 2, 3, 4]]), np.zeros(5))
    tm.points[:, 3] = [0, 25, 50, 75, 100]  # np.percentile interpolates linearly: q_p = p
    tf = pinned_tf(tm)
    np.testing.assert_allclose(tf.color[:, 0], [1, 25.5, 50, 74.5, 99])
    np.testing.assert_allclose(tf.color[:, 1:], [[0.230, 0.299, 0.754], [0.552, 0.690, 0.996], [0.866, 0.866, 0.866],
                                                 [0.956, 0.604, 0.486], [0.706, 0.016, 0.150]])
    np.testing.assert_allclose(tf.extinction[:, 0], [1, 5, 25, 50, 75, 95, 99])
    np.testing.assert_allclose(tf.extinction[:, 1], 6 / 13 * np.array([0, 0.01, 0.03, 0.08, 0.2, 0.6, 1.0]))


def test_fit_view_fills_the_image():
    bounds = np.array([[-1.0, 0.0, -10.0], [1.0, 2.0, 10.0]])
    cam = datasets.View((0, 0, 1), (0, 1, 0), "fit").camera(bounds, 64)
    assert cam.ortho == pytest.approx(0.51 * 2.0)


USAGE_ERRORS = [  # (arguments, the exception, what its message must say)
    (["--datasets", "blunt_fin,nosuch"], UsageError, "unknown dataset"),
    (["--schedulers", "warp"], UsageError, "unknown scheduler"),
    (["--sizes", "big"], UsageError, "--sizes"),
    (["--param", "warp=2"], UsageError, "no scheduler takes a parameter 'warp'"),
    (["--param", "sets"], UsageError, "NAME=VALUE"),
    (["--param", "face_cache=hash"], UsageError, "--caches"),
    (["--param", "sets=many"], UsageError, "sets"),  # the scheduler's own type check
    (["--precision", "half"], UsageError, "unknown precision"),
]


@pytest.mark.parametrize("args, exc, match", USAGE_ERRORS, ids=[" ".join(a) for a, _, _ in USAGE_ERRORS])
def test_usage_errors(tmp_path, args, exc, match):
    with pytest.raises(exc, match=match):
        compare.main([*args, "-o", str(tmp_path)])


def test_missing_dataset_file_is_named(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        compare.main(["--data", str(tmp_path), "--datasets", "slac_pillbox", "-o", str(tmp_path / "o")])


def test_a_configuration_carries_its_parameters(tiny_mesh, tmp_path, device_spec):
    """--param reaches the schedulers that take it (and only them), in the label and in the record."""
    out = tmp_path / "study"
    assert study(tiny_mesh, out, device_spec, "--sizes", "16", "--schedulers", "tile,face", "--caches", "none,hash",
                 "--param", "sets=2", "--no-baseline") == 0
    recs = json.loads((out / "results.json").read_text())["records"]
    assert [r["label"] for r in recs] == ["tile[sets=2]", "tile+hash[sets=2]", "face", "face+hash"]
    assert [r["params"].get("sets") for r in recs] == [2, 2, None, None]
    assert [r["cache"] for r in recs] == ["none", "hash", "none", "hash"]
    assert recs[0]["tile_sets"] == 2 and all(r["lost_rays"] == 0 for r in recs)


@pytest.mark.slow
def test_study_measures_what_double_costs(tiny_mesh, tmp_path, device_spec):
    """--precision single,double: every configuration in both, the same rays and cell steps, float64 records
    labelled @double, a side-by-side table with the ratio; the baseline and the target check stay float32's."""
    out = tmp_path / "study"
    assert study(tiny_mesh, out, device_spec, "--sizes", "16", "--schedulers", "tile", "--caches", "none",
                 "--precision", "single,double") == 0
    doc = json.loads((out / "results.json").read_text())
    main = [r for r in doc["records"] if r["units"] == "all"]
    assert [(r["label"], r["precision"]) for r in main] == [("tile", "single"), ("tile@double", "double")]
    assert len({(r["rays"], r["cell_steps"]) for r in main}) == 1 and all(r["lost_rays"] == 0 for r in main)
    base = [r for r in doc["records"] if r["units"] == "1"]
    assert base and all(r["precision"] == "single" for r in base)
    text = (out / "tables.md").read_text()
    table = text.split("### What float64 costs")[1].split("###")[0]
    rows = [ln for ln in table.splitlines() if ln.startswith("| ") and "×" in ln]
    assert [ln.split(" | ")[2] for ln in rows] == ["tile"]
    for ln, r in zip(rows, sorted(main[1::2], key=lambda r: r["label"])):
        single = next(x for x in main if x["label"] == r["label"].split("@")[0])
        assert f"{r['traverse_median_s'] / single['traverse_median_s']:.2f}×" in ln
