"""vfray: exact, watertight VF-Ray volume rendering of tetrahedral meshes on any OpenCL device."""

__version__ = "0.1.0"

from .errors import (  # noqa: F401
    BuildError,
    CameraError,
    DeviceError,
    InputError,
    MeshError,
    OutputError,
    TransferFunctionError,
    VfrayError,
)
