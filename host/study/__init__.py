"""`vfray compare`: the scheduler study of the paper's §7 (Tables 2–5) on any OpenCL device."""

from .command import main  # noqa: F401
