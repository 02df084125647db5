"""The scheduler contract (Protocol, parameter table, work record) and the pure NumPy parts of the schedulers."""

import argparse
import re

import numpy as np
import pytest

import vfray.schedulers as S
from vfray import stats
from vfray.camera import Camera
from vfray.cli import add_scheduler_arguments, build_parser
from vfray.errors import UsageError
from vfray.kernels import cl_dir
from vfray.options import RenderOptions
from vfray.schedulers import pixlist, tile
from vfray.schedulers.base import Param, SchedulerBase, Work, register


# -- the contract -----------------------------------------------------------------------------
@pytest.mark.parametrize("missing", ["programs", "trace"])
def test_registration_checks_the_protocol(missing):
    body = {"name": "incomplete", "PARAMS": (), "programs": lambda self: [], "trace": lambda self, frame: None}
    del body[missing]
    cls = type("Incomplete", (SchedulerBase,), body)
    with pytest.raises(TypeError, match=rf"Incomplete does not implement {missing}\b"):
        register(cls)
    assert "incomplete" not in S.REGISTRY


def test_registration_refuses_a_taken_name_and_a_bad_table():
    ok = {"programs": lambda self: [], "trace": lambda self, frame: None}
    with pytest.raises(ValueError, match="'ray' is taken"):
        register(type("Ray2", (SchedulerBase,), {"name": "ray", "PARAMS": (), **ok}))
    with pytest.raises(TypeError, match="PARAMS must be a tuple of Param"):
        register(type("Dicty", (SchedulerBase,), {"name": "dicty", "PARAMS": {"x": (int, 0, "")}, **ok}))
    clash = (Param("batch", str, "a", "a string batch"),)  # `--batch` is an int for the others
    with pytest.raises(TypeError, match="parameter batch is str"):
        register(type("Clash", (SchedulerBase,), {"name": "clash", "PARAMS": clash, **ok}))
    assert not {"dicty", "clash"} & set(S.REGISTRY)


@pytest.mark.parametrize("name", S.names())
def test_parameter_table_drives_docstring_help_and_flags(name):
    cls = S.REGISTRY[name]
    parser = argparse.ArgumentParser()
    add_scheduler_arguments(parser)
    flags = {a.dest: a for a in parser._actions}
    text = S.describe()
    for p in cls.all_params().values():
        assert re.search(rf"^\s*\| {p.name} \| {re.escape(str(p.default))} \| ", cls.__doc__, re.M), p.name
        assert f"{p.name}={p.default}" in text
        assert flags[p.name].option_strings == [p.flag] and flags[p.name].type is p.type


def test_every_parameter_reaches_the_command_line():
    # tile's `sets` had no flag before the parameter tables drove the parser
    args = build_parser().parse_args(["render", "m.vtu", "--scheduler", "tile", "--sets", "7", "--tiles", "3",
                                      "--face-cache", "hash", "--cache-size", "64"])
    s = RenderOptions.from_args(args).make_scheduler()
    assert (s.params["sets"], s.params["tiles"], s.params["face_cache"], s.params["cache_size"]) == (7, 3, "hash", 64)
    assert s.label() == "tile+hash[cache_size=64,tiles=3,sets=7]"
    args = build_parser().parse_args(["render", "m.vtu", "--scheduler", "ray", "--sets", "7"])
    with pytest.raises(UsageError, match=r"unknown option\(s\) sets for scheduler 'ray'"):
        RenderOptions.from_args(args)


def test_study_configurations_come_from_the_tables():
    confs = S.configurations()
    # every scheduler: packets of 1, 8 and 16 lanes without the cache; with it, width 1 alone (study_unless)
    assert confs == [(n, {"face_cache": c, "packet": w}) for n in S.distributors()
                     for c, w in (("none", 1), ("none", 8), ("none", 16), ("hash", 1))]
    assert S.configurations(["ray"], packet=0) == [("ray", {"face_cache": c, "packet": 0}) for c in ("none", "hash")]
    assert S.configurations(["tile"], face_cache="none", sets=5, packet=16) == [
        ("tile", {"face_cache": "none", "sets": 5, "packet": 16})]
    with pytest.raises(UsageError, match="unknown scheduler 'nope'"):
        S.configurations(["nope"])


def test_statistics_are_built_from_the_work_record():
    class _NoCounters:
        def read_counter(self, name, n):
            return None

    w = Work("work-item (one ray)", np.array([3, 1, 0, 8]), np.array([1, 1, 0, 2]), 2, {"pixlist_size": 64})
    st = S.create("ray").statistics(w, _NoCounters())
    assert st["cell_steps"] == 12 and st["launches"] == 2 and st["pixlist_size"] == 64
    assert st["work_per_item"]["cell_steps"] == {"min": 0, "mean": 3.0, "max": 8, "count": 4, "imbalance": 8 / 3}
    assert st["work_per_item"]["pixels"]["max"] == 2


def test_stats_slots_mirror_the_header():
    """vfray.stats mirrors the VF_STAT_* slots and VF_NSTATS of the kernels, defined once."""
    defs = {}
    for h in sorted(cl_dir().glob("*.h")):
        for name, value in re.findall(r"^#define (VF_STAT_\w+|VF_NSTATS)\s+(\d+)", h.read_text(), re.M):
            assert name not in defs, f"{name} defined twice (cl/{h.name})"
            defs[name] = int(value)
    assert defs == stats.NAMES


# -- tile_sets (seed §6.4) ---------------------------------------------------------------------
def _tile_case(rng, n=400, W=256, H=192):
    i0 = rng.integers(0, W - 1, n)
    j0 = rng.integers(0, H - 1, n)
    bw = rng.integers(1, 40, n)
    bh = np.where(rng.random(n) < 0.05, rng.integers(60, 150, n), rng.integers(1, 12, n))  # a few huge faces
    bbox = np.stack([i0, j0, np.minimum(i0 + bw, W), np.minimum(j0 + bh, H)], axis=1).astype(np.int32)
    area = (bbox[:, 2] - bbox[:, 0]) * (bbox[:, 3] - bbox[:, 1])
    count = (area * rng.uniform(0.2, 0.6, n)).astype(np.int32)
    count[rng.random(n) < 0.1] = 0
    first_px = np.stack([bbox[:, 0] + 0.3, bbox[:, 1] + 0.7], axis=1)
    return first_px, count, bbox, W, H


def test_tile_sets_cover_every_visible_set_once_in_balanced_sets():
    rng = np.random.default_rng(7)
    first_px, count, bbox, W, H = _tile_case(rng)
    R, n_sets = 8, 32
    entries, start = tile.tile_sets(first_px, count, bbox, W, H, R, n_sets)
    # faces with an empty visible set are left out; every other face's box rows are covered once, in order
    assert set(entries[:, 0]) == set(np.flatnonzero(count > 0))
    for f in np.flatnonzero(count > 0):
        rows = entries[entries[:, 0] == f][:, 1:3]
        assert rows[0, 0] == bbox[f, 1] and rows[-1, 1] == bbox[f, 3] and np.all(rows[1:, 0] == rows[:-1, 1])
    # sets: non-empty, in order, at most n_sets, ending at the last entry
    assert start[0] == 0 and start[-1] == len(entries) and np.all(np.diff(start) > 0) and len(start) - 1 <= n_sets
    # faces follow the Morton order of their tiles
    ti = np.clip((first_px[entries[:, 0], 0] + 0.5) * R // W, 0, R - 1).astype(np.int64)
    tj = np.clip((first_px[entries[:, 0], 1] + 0.5) * R // H, 0, R - 1).astype(np.int64)
    assert np.all(np.diff(tile._morton(ti, tj)) >= 0)
    # balance: each set holds about total / n_sets pixels (one band more at most), huge faces cut into bands
    est = (count[entries[:, 0]] * (entries[:, 2] - entries[:, 1])
           // np.maximum(bbox[entries[:, 0], 3] - bbox[entries[:, 0], 1], 1))
    per_set = np.add.reduceat(est, start[:-1])
    target = count.sum() // n_sets
    assert per_set.max() <= 2 * target + est.max() and len(per_set) >= n_sets // 2


def test_tile_sets_of_an_empty_frame():
    entries, start = tile.tile_sets(np.zeros((3, 2)), np.zeros(3, np.int32), np.zeros((3, 4), np.int32), 8, 8, 2, 4)
    assert entries.shape == (0, 4) and list(start) == [0]


# -- host_visible_sets (seed §5.2) -------------------------------------------------------------
@pytest.mark.parametrize("kw", [dict(ortho=1.2), dict(fov=55.0)])
def test_host_visible_sets_superset_of_the_covered_pixels(kw, monkeypatch):
    """Every pixel whose centre lies clearly inside an entered face is listed, nothing clearly outside is,
    and chunking the boxes changes nothing (CHUNK_PIXELS made small)."""
    rng = np.random.default_rng(11)
    W, H = 48, 40
    cam = Camera(eye=(0.3, -0.2, 4.0), center=(0, 0, 0), up=(0, 1, 0), width=W, height=H, **kw)
    cs = cam.device_struct()
    P = rng.uniform(-1, 1, (60, 3, 3)) * [1.0, 1.0, 0.3]
    bbox = np.tile(np.array([0, 0, W, H], np.int32), (len(P), 1))
    face_count = np.ones(len(P), np.int32)
    face_count[::7] = 0                                          # the device found none there: skipped
    got = set()
    monkeypatch.setattr(pixlist, "CHUNK_PIXELS", 3000)
    for pairs in pixlist.host_visible_sets(cs, P, bbox, face_count):
        got |= set(map(tuple, pairs.tolist()))
    # brute force in float64: the ray of each pixel centre against each triangle, in the ray's own frame
    s = cs[0]
    o, r, u, fwd = (s[k][:3].astype(np.float64) for k in ("origin", "right", "up", "forward"))
    jj, ii = np.mgrid[0:H, 0:W]
    x, y = (2 * ii + 1) / W - 1, 1 - (2 * jj + 1) / H
    if cam.perspective:
        d = fwd + (x * s["scale"][0])[..., None] * r + (y * s["scale"][1])[..., None] * u
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        uu = r - (d @ r)[..., None] * d
        uu /= np.linalg.norm(uu, axis=-1, keepdims=True)
        vv = np.cross(uu, d)
        org = np.broadcast_to(o, d.shape)
    else:
        org = o + (x * s["scale"][0])[..., None] * r + (y * s["scale"][1])[..., None] * u
        uu, vv = np.broadcast_to(r, org.shape), np.broadcast_to(u, org.shape)
    for fi in range(len(P)):
        q = P[fi][None, None] - org[..., None, :]                  # (H, W, 3, 3)
        px, py = np.einsum("hwvk,hwk->hwv", q, uu), np.einsum("hwvk,hwk->hwv", q, vv)
        e = np.stack([px[..., k] * py[..., (k + 1) % 3] - py[..., k] * px[..., (k + 1) % 3] for k in range(3)], -1)
        pix = (jj * W + ii)
        inside = set(pix[np.all(e > 1e-6, axis=-1)].tolist())
        outside = set(pix[np.any(e < -1e-2, axis=-1)].tolist())
        listed = {p for f, p in got if f == fi}
        if face_count[fi] == 0:
            assert not listed
            continue
        assert inside <= listed, f"face {fi}: covered pixels not listed"
        assert not (listed & outside), f"face {fi}: pixels clearly outside listed"
    assert len(got) > 100
