"""One small exception hierarchy; the command turns each into a one-line message."""


class VfrayError(Exception):
    """Base of every error vfray raises on purpose. `exit_code` is what the command returns."""

    exit_code = 1

    def __init__(self, what: str, where: str | None = None):
        self.what = what
        self.where = where
        super().__init__(f"{what} ({where})" if where else what)


class UsageError(VfrayError):
    """Bad command-line usage (exit status 2)."""

    exit_code = 2


class InputError(VfrayError):
    """A file that cannot be read or understood."""


class MeshError(InputError):
    """A mesh that is read but cannot be rendered correctly (bad indices, NaN, non-manifold...)."""


class TransferFunctionError(InputError):
    """A transfer function that is malformed."""


class CameraError(InputError):
    """A camera or image size that defines no valid view."""


class DeviceError(VfrayError):
    """No OpenCL platform, unknown device, or a device too small for the work."""


class BuildError(DeviceError):
    """An OpenCL program failed to build; the message carries the build log."""


class BudgetError(VfrayError):
    """A frame whose smallest image block does not fit the memory budget (--max-memory)."""


class OutputError(VfrayError):
    """An output path that cannot be written."""
