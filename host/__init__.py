"""vfray: exact, watertight VF-Ray volume rendering of tetrahedral meshes on any OpenCL device.

    import vfray
    mesh = vfray.load("wing.vtu", scalar="pressure")
    vfray.render(mesh).save("wing.exr")

See the README's "From Python" for the whole API (vfray.api).

This folder, host/, is the `vfray` package, and schedulers/ is `vfray.schedulers` (setup.cfg's package_dir):
the checkout's top level shows the architecture (the kernels in cl/, the host in host/, the paper's work
distributors in schedulers/, each behind one contract), while users import one name. host/ holds the
pipeline and its parts; its subpackages are the ways of sharing a frame (parallel/), the command line (cli/),
the readers (readers/) and the study (study/)."""

from . import runtimes  # noqa: F401, I001  first: it wires Intel's CPU runtime before any platform query
from . import datasets  # noqa: F401
from .api import Image, Mesh, Renderer, load, render, render_to_file  # noqa: F401
from .camera import Camera  # noqa: F401
from .errors import (  # noqa: F401
    BuildError,
    CameraError,
    DeviceError,
    InputError,
    MeshError,
    OutputError,
    TransferFunctionError,
    UsageError,
    VfrayError,
)
from .options import RenderOptions  # noqa: F401
from .orbit import orbit  # noqa: F401
from .tf import TransferFunction  # noqa: F401
from .version import __version__  # noqa: F401
from .viewer import view  # noqa: F401  (trame is imported only when a page starts)

__all__ = ["Camera", "Image", "Mesh", "RenderOptions", "Renderer", "TransferFunction", "datasets", "load", "orbit",
           "render", "render_to_file", "view",
           "BuildError", "CameraError", "DeviceError", "InputError", "MeshError", "OutputError",
           "TransferFunctionError", "UsageError", "VfrayError", "__version__"]
