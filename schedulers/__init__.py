"""Work distributors, one per strategy of the seed paper, chosen by name."""

# Explicit list: importing a module registers its scheduler.
from . import face, pixlist, ray, tile  # noqa: F401,E402

# isort: split
from . import auto  # noqa: F401,E402  (after the others: its parameters, and its help table, are theirs)
from .base import (  # noqa: F401
    AUTO,
    CACHE_PARAMS,
    DEFAULT,
    REGISTRY,
    Footprint,
    FrameShape,
    Param,
    Scheduler,
    SchedulerBase,
    Work,
    all_params,
    configurations,
    create,
    describe,
    distributors,
    names,
    register,
)
