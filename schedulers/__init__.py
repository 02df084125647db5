"""Work distributors, one per strategy of the seed paper, chosen by name."""

from .base import (  # noqa: F401
    CACHE_PARAMS, REGISTRY, Param, Scheduler, SchedulerBase, Work, all_params, configurations, create, describe, names,
    register,
)

# Explicit list: importing a module registers its scheduler.
from . import ray, face, pixlist, tile  # noqa: F401,E402
