"""Shared fixtures: the datasets folder and the OpenCL device (PYOPENCL_CTX, else the CPU runtime that builds
here, PoCL first)."""

import pathlib

import pytest


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="run long fuzzing and large-image tests")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="long run: pass --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def data_dir() -> pathlib.Path:
    """The datasets folder: vfray.datasets.data_dir() (the package's own data, or $VFRAY_DATA). Missing data
    is a failure, never a skip."""
    from vfray import datasets
    from vfray.errors import InputError

    path = datasets.data_dir()
    origin = "$VFRAY_DATA" if path != datasets.PACKAGE_DATA else "the package's data folder"
    assert path.is_dir(), f"datasets folder not found: {path} ({origin})"
    missing = [rel for rel in ("blunt_fin/bluntfin.vts",) if not (path / rel).is_file()]
    for name in datasets.PAPER:
        try:
            datasets.paths(name, path)
        except InputError as exc:
            missing.append(str(exc))
    assert not missing, f"datasets incomplete in {path} ({origin}): " + "; ".join(missing)
    return path


@pytest.fixture(scope="session")
def device_spec() -> str:
    """The device the suite runs on: $PYOPENCL_CTX if set, else the CPU runtime that builds here, PoCL first
    (vfray.device.suite_spec). The one place a test names a device.

    A spec that finds no device, or no CPU runtime that builds, fails every test that asks for it (never a
    skip)."""
    from vfray.device import builds, find_device, list_devices, suite_spec
    from vfray.errors import DeviceError

    spec = suite_spec()
    if spec is None:
        why = "; ".join(f"{s} {d.name.strip()}: {builds(d)[1]}" for s, _p, d in list_devices()) or "no device"
        pytest.fail(f"no OpenCL CPU runtime builds here and PYOPENCL_CTX is unset ({why})", pytrace=False)
    try:
        find_device(spec)
    except DeviceError as exc:
        pytest.fail(f"no OpenCL device for the suite (PYOPENCL_CTX={spec!r}): {exc}", pytrace=False)
    return spec


@pytest.fixture(scope="session")
def dev(device_spec):
    """The opened device (context and profiling queue) for `device_spec`."""
    from vfray.device import open_device

    return open_device(device_spec)
