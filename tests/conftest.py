"""Shared fixtures: the datasets folder and the OpenCL device (PoCL unless PYOPENCL_CTX says otherwise)."""

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent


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
    """The shared datasets (../shared/data beside the checkout, or $VFRAY_DATA). Missing data is a failure."""
    path = pathlib.Path(os.environ.get("VFRAY_DATA", REPO.parent / "shared" / "data"))
    assert path.is_dir(), f"datasets folder not found: {path} (set VFRAY_DATA)"
    return path


@pytest.fixture(scope="session")
def device_spec() -> str:
    """The device the suite runs on: $PYOPENCL_CTX if set, else PoCL. The one place a test names a device.

    A spec that finds no device fails every test that asks for it (never a skip)."""
    from vfray.device import find_device
    from vfray.errors import DeviceError

    spec = os.environ.get("PYOPENCL_CTX") or "pocl"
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
