"""The kernels' working precision (cl/vf_real.h): float32 by default, float64 with `--precision double`.

One kernel source serves both; the precision is a build define (VF_DOUBLE), and the host arrays the
kernels read and write (positions, scalars, the camera, the transfer function, fragments, the image)
take its dtype.  Float64 is for meshes whose smallest cells float32 positions cannot hold (e.g.
a 10 m domain with 1 µm wall cells; vfray.mesh warns at load); it needs cl_khr_fp64 on the device."""

from __future__ import annotations

import dataclasses

import numpy as np

from .errors import DeviceError, UsageError


@dataclasses.dataclass(frozen=True)
class Precision:
    name: str            # "single" or "double" (the command line's word)
    dtype: np.dtype      # of every real the kernels read or write

    @property
    def double(self) -> bool:
        return self.dtype == np.float64

    @property
    def real_bytes(self) -> int:
        return self.dtype.itemsize

    @property
    def vec4_bytes(self) -> int:
        """A real4 (a point, a colour, a fragment, a face plane)."""
        return 4 * self.dtype.itemsize

    def defines(self) -> dict:
        """The build defines (added to every program the renderer builds)."""
        return {"VF_DOUBLE": True} if self.double else {}

    def check(self, device) -> None:
        """Raise DeviceError naming DEVICE where it cannot run this precision."""
        if self.double and not device.has_fp64:
            raise DeviceError("--precision double needs float64 kernels (cl_khr_fp64), which this device lacks",
                              device.name)


SINGLE = Precision("single", np.dtype(np.float32))
DOUBLE = Precision("double", np.dtype(np.float64))
# the command line's words, and NumPy's names for the same
_NAMES = {"single": SINGLE, "float32": SINGLE, "double": DOUBLE, "float64": DOUBLE}
CHOICES = ("single", "double")


def get(precision: str | Precision | None) -> Precision:
    """SINGLE for None; a Precision as it is; else by name (single, double, float32, float64)."""
    if precision is None:
        return SINGLE
    if isinstance(precision, Precision):
        return precision
    try:
        return _NAMES[str(precision).lower()]
    except KeyError:
        raise UsageError("--precision must be single or double", repr(precision)) from None
