"""Print the device the test suite runs on (scripts/test says it before pytest starts): vfray.device.suite_spec,
the rule tests/conftest.py's `device_spec` fixture follows."""

import sys

from vfray.device import describe, find_device, suite_spec

spec = suite_spec()
if spec is None:
    print("vfray: no OpenCL CPU runtime builds here and PYOPENCL_CTX is unset (`vfray devices` says why)")
    sys.exit(0)   # the suite itself then fails, each test naming the reason
print(f"vfray: the suite runs on {spec} {describe(find_device(spec))}")
