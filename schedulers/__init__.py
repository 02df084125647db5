"""Work distributors, one per strategy of the seed paper, chosen by name."""

from .base import REGISTRY, Scheduler, SchedulerBase, create, describe, names, register  # noqa: F401

# Explicit list: importing a module registers its scheduler.
from . import ray, face, pixlist, tile  # noqa: F401,E402
