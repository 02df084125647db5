"""`auto`, the default scheduler (schedulers/auto.py): its rule, the parameters that choose a scheduler, and a
frame traced through it, which is the picked scheduler's frame bitwise and says which one it was."""

import subprocess
import sys

import numpy as np
import pytest

import meshgen
import vfray.schedulers as S
from vfray import tf as tfmod
from vfray.camera import Camera
from vfray.mesh import from_arrays
from vfray.pipeline import Pipeline
from vfray.schedulers.auto import pick, tile_sets
from vfray.schedulers.base import FrameShape


def _shape(size, units=2, cpu=True):
    return FrameShape(size, size, size, 1000, cpu, units)


def test_the_rule_on_a_cpu_and_a_gpu():
    assert pick(_shape(1024), {}, is_gpu=False)[0] == "tile"
    assert pick(_shape(512, units=16), {}, is_gpu=False)[0] == "tile"            # 256 sets for 16 units
    # a small frame: fewer tile sets than four per compute unit leaves cores idle; faces spread over them
    assert tile_sets(_shape(64)) == 4 and pick(_shape(64), {}, is_gpu=False)[0] == "face"
    assert tile_sets(_shape(128)) == 16 and pick(_shape(128), {}, is_gpu=False)[0] == "tile"
    assert pick(_shape(256, units=32), {}, is_gpu=False)[0] == "face"            # 64 sets for 32 units
    name, why = pick(_shape(1024, cpu=False), {}, is_gpu=True)
    assert name == "ray" and "not measured" in why
    # a band of a tall frame has its share of the sets (schedulers/tile.py)
    assert tile_sets(FrameShape(1024, 64, 1024, 0, True, 2)) == 64


@pytest.mark.parametrize("params", [{"tiles": 4}, {"sets": 3}])
def test_a_parameter_only_tile_takes_chooses_tile(params):
    name, why = pick(_shape(64, cpu=False), params, is_gpu=True)
    assert name == "tile" and next(iter(params)) in why
    sched = S.create("auto", **params).chosen(_shape(64), is_gpu=False)
    assert sched.name == "tile" and all(sched.params[k] == v for k, v in params.items())


def test_shared_parameters_pass_to_the_picked_scheduler():
    sched = S.create("auto", face_cache="hash", packet=4, group=3).chosen(_shape(1024), is_gpu=False)
    assert sched.name == "tile" and sched.cached and sched.params["packet"] == 4 and sched.params["group"] == 3
    # a parameter the picked one does not take is left out, not an error
    assert S.create("auto", tiles=0, batch=7).chosen(_shape(64), is_gpu=False).name == "face"


def test_auto_is_the_default_and_the_study_skips_it():
    assert S.DEFAULT == "auto" and "auto" in S.names() and "auto" not in S.distributors()
    assert {n for n, _ in S.configurations()} == set(S.distributors())


@pytest.mark.parametrize("size", [16, 96])
def test_a_frame_through_auto_is_the_picked_schedulers_and_names_it(dev, size):
    pts, tets = meshgen.block_with_hole(n=6, nz=3)
    tm = from_arrays(pts, tets, pts[:, 0] + 2 * pts[:, 2])
    c = np.array([0.5, 0.5, 0.5])
    cam = Camera(eye=c + [0.3, -4, 1.2], center=c, up=(0, 0, 1), width=size, height=size, ortho=0.8)
    tf = tfmod.default_for(tm)
    pipe = Pipeline(tm, dev)
    auto = S.create("auto")
    got = pipe.render(cam, tf, auto)
    expect, _why = pick(FrameShape.of(cam, 0, dev), {}, not dev.is_cpu)
    assert got.stats["scheduler_stats"]["scheduler"] == expect and auto.label() == f"auto({expect})"
    assert expect == ("face" if size == 16 else "tile") or not dev.is_cpu
    same = pipe.render(cam, tf, S.create(expect))
    assert np.array_equal(got.image, same.image, equal_nan=True) and got.stats["lost_rays"] == 0


def test_scheduler_help_says_what_auto_picks_here(device_spec):
    p = subprocess.run([sys.executable, "-m", "vfray", "render", "--scheduler", "help", "--device", device_spec],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "auto: The fastest scheduler" in p.stdout and "auto here" in p.stdout
    assert "1024x1024 on " in p.stdout and ("tile (a CPU" in p.stdout or "ray (a GPU" in p.stdout)


def test_the_summary_line_and_stats_name_the_scheduler_used(tmp_path, device_spec, capsys):
    import json

    import meshio

    from vfray.cli import main

    pts, tets = meshgen.block_with_hole(n=6, nz=3)
    meshio.write(str(tmp_path / "m.vtu"), meshio.Mesh(pts, [("tetra", tets)], point_data={"f": pts[:, 0]}))
    assert main(["render", str(tmp_path / "m.vtu"), "--width", "96", "--height", "80", "--device", device_spec,
                 "-o", str(tmp_path / "o.exr"), "--stats", str(tmp_path / "s.json")]) == 0
    st = json.loads((tmp_path / "s.json").read_text())
    used = st["scheduler_stats"]["scheduler"]
    assert st["scheduler"] == f"auto({used})" and f", auto({used}): traverse" in capsys.readouterr().err
