"""The work-distributor Protocol, the registry, and `create(name, **params)`.

A scheduler decides how the rays of the visible sets are handed to the device's
work-items (seed §5–§6).  The frame (host/render.py) has already found the visible
faces, their bounding boxes and the per-pixel fragment slots; the scheduler launches
the traversal through `frame.launch` and returns its statistics.  Every scheduler
writes the same fragments, so every scheduler gives the same image."""

from __future__ import annotations

from typing import ClassVar, Protocol, runtime_checkable

from vfray.errors import UsageError

# name -> (type, default, help); shared by every scheduler
CACHE_PARAMS = {
    "face_cache": (str, "none", "face-buffer cache: none | hash (seed §6.2)"),
    "cache_size": (int, 256, "entries of the hash table (rounded up to a power of two)"),
}


@runtime_checkable
class Scheduler(Protocol):
    name: ClassVar[str]
    params: dict

    def programs(self) -> list[tuple[str, dict]]:
        """(source, defines) of every program this scheduler launches, to build them before timing."""

    def trace(self, frame) -> dict:
        """Launch the traversal of every visible set; return stats (cell_steps, launches, work per work-item...)."""

    def empty_stats(self) -> dict:
        """Stats of a frame with nothing to trace."""


class SchedulerBase:
    """Parameter checking and the face-buffer cache option shared by every scheduler."""

    name: ClassVar[str] = ""
    PARAMS: ClassVar[dict] = {}

    def __init__(self, **params):
        spec = {**self.all_params()}
        unknown = sorted(set(params) - set(spec))
        if unknown:
            raise UsageError(f"unknown option(s) {', '.join(unknown)} for scheduler '{self.name}'",
                             f"valid: {', '.join(sorted(spec))}")
        self.params = {}
        for key, (typ, default, _help) in spec.items():
            value = params.get(key, default)
            if value is not None:
                try:
                    value = typ(value)
                except (TypeError, ValueError):
                    raise UsageError(f"option {key} of scheduler '{self.name}' must be {typ.__name__}", repr(value)) from None
            self.params[key] = value
        if self.params["face_cache"] not in ("none", "hash"):
            raise UsageError(f"unknown face cache '{self.params['face_cache']}'", "valid: none, hash")
        size = self.params["cache_size"]
        if not 1 <= size <= 1 << 16:
            raise UsageError("cache_size must lie in 1..65536", str(size))
        self.cache_log2 = max(1, (size - 1).bit_length())

    @classmethod
    def all_params(cls) -> dict:
        return {**CACHE_PARAMS, **cls.PARAMS}

    @property
    def cached(self) -> bool:
        return self.params["face_cache"] == "hash"

    @property
    def cache_entries(self) -> int:
        return 1 << self.cache_log2 if self.cached else 0

    def cache_defines(self) -> dict:
        if not self.cached:
            return {}
        return {"VF_CACHE_SIZE": self.cache_entries, "VF_CACHE_LOG2": self.cache_log2}

    def label(self) -> str:
        return f"{self.name}+{self.params['face_cache']}" if self.cached else self.name

    def empty_stats(self) -> dict:
        return {"cell_steps": 0, "launches": 0}

    # -- face-buffer cache plumbing shared by the entry kernels ---------------
    def cache_args(self, frame, tables: int = 1) -> tuple:
        """__local (key, tag, plane, grad) arrays for `tables` hash tables, plus the hit/miss counters."""
        if not self.cached:
            return ()
        import numpy as np
        import pyopencl as cl

        from vfray.errors import DeviceError

        e = self.cache_entries * tables
        need = e * (4 + 4 + 16 + 16)
        if need > frame.device.local_mem_bytes:
            raise DeviceError(f"face-buffer cache needs {need} bytes of local memory, the device has "
                              f"{frame.device.local_mem_bytes}", "lower --cache-size or --group")
        if getattr(self, "_cache_frame", None) is not frame:
            self._cache_frame = frame
            self._cache_buf = frame.buffer(8, np.zeros(2, np.int32))
        return (cl.LocalMemory(4 * e), cl.LocalMemory(4 * e), cl.LocalMemory(16 * e), cl.LocalMemory(16 * e),
                self._cache_buf)

    def cache_stats(self, frame) -> dict:
        if not self.cached or getattr(self, "_cache_frame", None) is not frame:
            return {}
        import numpy as np
        import pyopencl as cl

        hm = np.empty(2, np.int32)
        cl.enqueue_copy(frame.renderer.queue, hm, self._cache_buf, is_blocking=True)
        total = int(hm[0]) + int(hm[1])
        return {"cache_hits": int(hm[0]), "cache_misses": int(hm[1]), "cache_hit_rate": hm[0] / total if total else 0.0}

    def read_work(self, frame, buf, n: int):
        import numpy as np
        import pyopencl as cl

        out = np.empty(n, np.int32)
        if n:
            cl.enqueue_copy(frame.renderer.queue, out, buf, is_blocking=True)
        return out


REGISTRY: dict[str, type] = {}


def register(cls):
    if not cls.name or cls.name in REGISTRY:
        raise ValueError(f"scheduler name '{cls.name}' is empty or taken")
    REGISTRY[cls.name] = cls
    return cls


def names() -> list[str]:
    return sorted(REGISTRY)


def create(name: str, **params):
    if name not in REGISTRY:
        raise UsageError(f"unknown scheduler '{name}'", f"valid: {', '.join(names())}")
    return REGISTRY[name](**params)


def describe() -> str:
    """Text for `--scheduler help`: each scheduler's docstring and parameters."""
    out = []
    for n in names():
        cls = REGISTRY[n]
        out.append(f"{n}: {(cls.__doc__ or '').strip().splitlines()[0]}")
        for key, (typ, default, help_) in cls.all_params().items():
            out.append(f"    {key}={default!s:<8} {help_}")
    return "\n".join(out)
