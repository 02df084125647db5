"""Names that moved, kept for one release: using one warns (DeprecationWarning) and names its new place."""

from __future__ import annotations

import functools
import warnings


def warn(old: str, new: str, stacklevel: int = 3) -> None:
    warnings.warn(f"{old} is now {new}; the old name goes in the next release", DeprecationWarning,
                  stacklevel=stacklevel)


def module_getattr(module: str, moved: dict):
    """A module's __getattr__ for MOVED {old name: (new dotted name, the object)}: the object, with a warning."""
    def __getattr__(name):
        if name in moved:
            new, value = moved[name]
            warn(f"{module}.{name}", new)
            return value
        raise AttributeError(f"module {module!r} has no attribute {name!r}")
    return __getattr__


def renamed(old: str, new: str, func):
    """FUNC under its OLD name: the same call, with a warning."""
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        warn(old, new)
        return func(*args, **kwargs)
    return wrapper
