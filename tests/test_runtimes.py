"""Which runtime the suite and the user get, and what a device that cannot build says: Intel's CPU runtime wired
in without touching a user's loader variables, SPECs that keep their meaning, PoCL's unknown-CPU failure as one
line (render, `vfray devices`, the bootstrap's fallback), and two CPU runtimes that agree where both build.

This module is the stated exception to "only conftest.py names a device": it tests device selection itself
(with stand-in devices), and its cross-runtime test opens every CPU runtime that builds here.
"""

import os
import pathlib
import subprocess
import sys
import types

import numpy as np
import pytest

import meshgen
from helpers import assert_image_close, configs
from vfray import cli, device, kernels, runtimes
from vfray import datasets as registry
from vfray.camera import Camera
from vfray.errors import BuildError
from vfray.mesh import from_arrays
from vfray.pipeline import render_prepared as render

REPO = pathlib.Path(__file__).resolve().parent.parent


# ---------------------------------------------------------------------------------------------------------------
# wiring Intel's runtime
# ---------------------------------------------------------------------------------------------------------------

@pytest.fixture()
def intel_lib(monkeypatch, tmp_path):
    lib = tmp_path / "lib" / runtimes.INTEL_LIB
    monkeypatch.setattr(runtimes, "intel_library", lambda: lib)
    return str(lib)


def test_wiring_names_the_library_and_marks_it(intel_lib):
    env = {}
    assert runtimes.wire_intel_cpu(env) == intel_lib
    assert env == {runtimes.ICD_FILENAMES: intel_lib, runtimes.WIRED: intel_lib}
    # a child's environment, inherited: kept as it is
    assert runtimes.wire_intel_cpu(env) == intel_lib and env[runtimes.ICD_FILENAMES] == intel_lib


@pytest.mark.parametrize("user", [{runtimes.ICD_FILENAMES: "/opt/mine/libfoo.so"},
                                  {runtimes.ICD_VENDORS: "/opt/mine/vendors"},
                                  {runtimes.NO_WIRING: "1"}])
def test_wiring_leaves_a_users_variables_alone(intel_lib, user):
    env = dict(user)
    assert runtimes.wire_intel_cpu(env) is None
    assert env == user


def test_wiring_without_the_runtime_does_nothing(monkeypatch):
    monkeypatch.setattr(runtimes, "intel_library", lambda: None)
    env = {}
    assert runtimes.wire_intel_cpu(env) is None and env == {}


def test_child_process_keeps_the_parents_wiring(tmp_path):
    """A child (an xdist worker, an MPI rank, `python -m vfray`) sees vfray's value as vfray's, not as a user's."""
    lib = str(tmp_path / runtimes.INTEL_LIB)
    env = {k: v for k, v in os.environ.items() if k not in (runtimes.ICD_VENDORS,)}
    env.update({runtimes.ICD_FILENAMES: lib, runtimes.WIRED: lib})
    code = "import os, vfray.runtimes as r; print(r.wired(), os.environ[r.ICD_FILENAMES])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", lib]


def test_wired_platform_is_listed_last():
    """`0:0` keeps its meaning: the platform vfray wired in itself comes after every other."""
    order = [runtimes.is_wired_platform(p) for p in device.platforms()]
    assert order == sorted(order)


# ---------------------------------------------------------------------------------------------------------------
# SPECs, against stand-in devices
# ---------------------------------------------------------------------------------------------------------------

def _fake(platform_name, name, kind="CPU"):
    import pyopencl as cl

    plat = types.SimpleNamespace(name=platform_name, version="OpenCL 3.0", vendor="x")
    return types.SimpleNamespace(name=name, platform=plat, version="OpenCL 3.0", driver_version="1",
                                 max_compute_units=2, double_fp_config=0, extensions="",
                                 type=getattr(cl.device_type, kind), int_ptr=id(plat) + hash(name) % 997)


@pytest.fixture()
def fake_devices(monkeypatch):
    devs = [_fake("Portable Computing Language", "pthread-Intel(R) Xeon(R) Gold 6338"),
            _fake("Intel(R) OpenCL", "Intel(R) Xeon(R) Gold 6338"),
            _fake("NVIDIA CUDA", "NVIDIA H100", kind="GPU")]
    listing = [(f"{i}:0", d.platform, d) for i, d in enumerate(devs)]
    monkeypatch.setattr(device, "list_devices", lambda: listing)
    monkeypatch.delenv("PYOPENCL_CTX", raising=False)
    return devs


def test_name_specs_match_the_platform_first(fake_devices):
    pocl, intel, gpu = fake_devices
    assert device.find_device("intel") is intel          # Intel's platform, not PoCL's "pthread-Intel(R) Xeon"
    assert device.find_device("pocl") is pocl
    assert device.find_device("nvidia") is gpu
    assert device.find_device("xeon") is pocl             # a device-name word: the first device holding it
    assert device.find_device("1:0") is intel


def test_default_device_order(fake_devices, monkeypatch):
    """PYOPENCL_CTX, else a GPU that builds, else PoCL if it builds, else Intel's CPU runtime; the suite's CPU
    runtime is chosen the same way, PoCL first."""
    pocl, intel, gpu = fake_devices
    broken = set()
    monkeypatch.setattr(device, "builds", lambda d: (d.int_ptr not in broken, "" if d.int_ptr not in broken else "x"))
    assert device.find_device() is gpu
    assert device.default_cpu() is pocl and device.cpu_spec() == "0:0"
    broken.add(gpu.int_ptr)
    assert device.find_device() is pocl
    broken.add(pocl.int_ptr)
    assert device.find_device() is intel and device.cpu_spec() == "1:0"
    broken.add(intel.int_ptr)
    assert device.cpu_spec() is None
    monkeypatch.setenv("PYOPENCL_CTX", "nvidia")
    assert device.find_device() is gpu and device.suite_spec() == "nvidia"


# ---------------------------------------------------------------------------------------------------------------
# a device that cannot build: one line
# ---------------------------------------------------------------------------------------------------------------

UNKNOWN_CPU_LOG = ("clBuildProgram failed: BUILD_PROGRAM_FAILURE\n\nBuild on <pyopencl.Device 'pthread-x'>:\n\n"
                   "error: unknown target CPU 'generic'\nDevice pthread-x failed to build the program\n")


def test_forced_probe_failure_marks_the_device(dev, monkeypatch, capsys):
    monkeypatch.setenv(runtimes.PROBE_FAIL, dev.device.platform.name.strip())
    ok, why = device.builds(dev.device)
    assert not ok and "unknown target CPU" in why and "\n" not in why
    assert cli.main(["devices"]) == 0
    out = capsys.readouterr().out
    assert "unusable: unknown target CPU (forced by" in out
    assert cli.main(["devices", "--probe", device.cpu_spec() or "0:0"]) in (0, 3)


def test_probe_is_cached_per_cpu(dev, monkeypatch, tmp_path):
    """The probe builds once, then reads its answer; another CPU (another signature) probes again."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    calls = []
    monkeypatch.setattr(runtimes, "_build_probe", lambda d: calls.append(1) or (True, ""))
    assert device.builds(dev.device) == (True, "") and device.builds(dev.device) == (True, "")
    assert len(calls) == 1 and (tmp_path / "vfray" / "probes.json").is_file()
    monkeypatch.setattr(runtimes, "cpu_signature", lambda: "vendor_id=Other|cpu family=99")
    device.builds(dev.device)
    assert len(calls) == 2


def test_unknown_cpu_is_one_line_and_writes_nothing(dev, device_spec, monkeypatch, capsys, tmp_path):
    import pyopencl as cl

    def failing_build(self, *a, **k):
        raise cl.RuntimeError(UNKNOWN_CPU_LOG)

    monkeypatch.setattr(kernels, "_PROGRAMS", {})       # nothing built yet in this process
    monkeypatch.setattr(cl.Program, "build", failing_build)
    pts, tets = meshgen.block_with_hole(n=3, nz=1)
    mesh_path = tmp_path / "m.vtu"
    import meshio

    meshio.write(str(mesh_path), meshio.Mesh(pts, [("tetra", tets)], point_data={"s": pts[:, 0]}))
    out = tmp_path / "x.exr"
    rc = cli.main(["render", str(mesh_path), "-o", str(out), "--width", "8", "--height", "8",
                   "--device", device_spec])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and not out.exists() and not list(tmp_path.glob("*.tmp*"))
    assert len(err) == 1 and "unknown target CPU" in err[0] and "intel-cpu" in err[0] and "this CPU (" in err[0], err
    with pytest.raises(BuildError) as info:       # --debug: the typed error, the build log as its cause
        cli.main(["--debug", "render", str(mesh_path), "-o", str(out), "--width", "8", "--height", "8",
                  "--device", device_spec])
    assert "unknown target CPU 'generic'" in str(info.value.__cause__)


def test_bootstrap_installs_the_fallback_where_pocl_cannot_build(tmp_path):
    """scripts/_bootstrap.sh with the PoCL probe forced to fail: it says so in one line, installs the intel-cpu
    extra, records it in the stamp, and does not install again on the next run. Its pip is a stand-in that logs
    what it is asked (the real install is what `.ci/run` does on a fresh clone)."""
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    pip_log = tmp_path / "pip.log"
    py = venv / "bin" / "python"
    py.write_text(f'#!/bin/bash\nif [ "$1 $2" = "-m pip" ]; then echo "$*" >> "{pip_log}"; exit 0; fi\n'
                  f'exec "{sys.executable}" "$@"\n')
    py.chmod(0o755)
    env = dict(os.environ, VFRAY_VENV=str(venv), **{runtimes.PROBE_FAIL: "pocl"})
    cmd = ["bash", "-c", f'source "{REPO}/scripts/_bootstrap.sh"']
    first = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert first.returncode == 0, first.stderr
    assert "unknown target CPU (forced by" in first.stderr
    assert "installing Intel's OpenCL CPU runtime (vfray[intel-cpu]" in first.stderr
    installs = pip_log.read_text().splitlines()
    assert any(line.endswith(f"{REPO}[test,intel-cpu]") for line in installs), installs
    assert "extras: intel-cpu" in (venv / ".vfray-installed").read_text()
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and pip_log.read_text().splitlines() == installs, again.stderr


# ---------------------------------------------------------------------------------------------------------------
# two CPU runtimes agree
# ---------------------------------------------------------------------------------------------------------------

def _cpu_runtimes():
    """One device per CPU platform that builds here, as (SPEC, device)."""
    out, seen = [], set()
    for spec, plat, dev in device.list_devices():
        if device.is_cpu(dev) and plat.name not in seen and device.builds(dev)[0]:
            seen.add(plat.name)
            out.append((spec, dev))
    return out


def test_cpu_runtimes_agree(tmp_path):
    """The harness views of Blunt Fin and a random mesh: every scheduler x cache within 1e-5 between the CPU
    runtimes that build here (PoCL and Intel's on an Intel machine)."""
    found = _cpu_runtimes()
    if len(found) < 2:
        names = ", ".join(f"{s} {d.platform.name.strip()}" for s, d in found) or "none"
        pytest.skip(f"needs two CPU runtimes that build; here only: {names}")
    (spec_a, _), (spec_b, _) = found[:2]
    dev_a, dev_b = device.open_device(spec_a), device.open_device(spec_b)
    rng = np.random.default_rng(7)
    pts, tets = meshgen.random_delaunay(rng, 60)
    s = np.sin(3 * pts[:, 0]) + pts[:, 1] * pts[:, 2] * 2
    tf_r = meshgen.random_tf(rng, float(s.min()), float(s.max()), 4, 5, 6.0)
    scenes = [(from_arrays(pts, tets, s), tf_r, Camera(eye=(2.2, 1.7, 2.9), center=(0.45, 0.5, 0.55), up=(0.1, 1, 0),
                                                       width=23, height=19, ortho=0.9)),
              (from_arrays(pts, tets, s), tf_r, Camera(eye=(1.9, -1.2, 2.1), center=(0.5, 0.5, 0.5), up=(0, 0, 1),
                                                       width=23, height=19, fov=45.0))]
    from vfray.study.pinned import pinned_tf

    for view in registry.VIEWS:
        ds = registry.with_view(registry.get("blunt_fin"), view)
        mesh = registry.load_prepared(ds)
        scenes.append((mesh, pinned_tf(mesh), ds.view.camera(mesh.bounds, 64)))
    for k, (mesh, tf, cam) in enumerate(scenes):
        for sched, cache in configs():
            a = render(mesh, cam, tf, sched, dev_a, face_cache=cache)
            b = render(mesh, cam, tf, sched, dev_b, face_cache=cache)
            assert a.stats["lost_rays"] == 0 and b.stats["lost_rays"] == 0, (k, sched, cache)
            assert_image_close(a.image, b.image.astype(np.float64), 1e-5, tmp_path, f"scene{k}_{sched}_{cache}")
