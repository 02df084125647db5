"""vfray: exact, watertight VF-Ray volume rendering of tetrahedral meshes on any OpenCL device."""

__version__ = "0.1.0"

from .errors import VfrayError, InputError, MeshError, TransferFunctionError, CameraError, DeviceError, BuildError, OutputError  # noqa: F401
