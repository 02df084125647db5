"""Work distributors, one per strategy of the seed paper, chosen by name."""

from .base import REGISTRY, Scheduler, SchedulerBase, create, describe, names, register  # noqa: F401
from . import ray  # noqa: F401  (explicit list: each module registers its scheduler)
