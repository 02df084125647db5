"""The work-distributor contract: the Protocol, the parameter table, the work record, the registry and `create`.

A scheduler decides how the rays of the visible sets are handed to the device's
work-items (seed §5–§6).  The renderer has already found the visible faces, their
bounding boxes and the per-pixel fragment slots; the scheduler sees them only through
the `Frame` (vfray.frame), launches the traversal through `frame.launch`, and returns a
`Work` record of what each work unit did; the base class turns that into statistics.
Every scheduler writes the same fragments, so every scheduler gives the same image.

A new scheduler is one module here (a `SchedulerBase` subclass with `name`, `PARAMS`,
`programs` and `trace`, decorated with `@register`), its entry kernel in cl/, and one
line in `schedulers/__init__.py`."""

from __future__ import annotations

import dataclasses
from typing import ClassVar, Protocol

import numpy as np

from vfray.errors import DeviceError, UsageError
from vfray.stats import summarize


@dataclasses.dataclass(frozen=True)
class Param:
    """One scheduler parameter: it drives `--scheduler help`, the docstring, the command-line flag and the study."""

    name: str
    type: type
    default: object
    help: str
    choices: tuple = ()
    study: tuple = ()        # values `vfray compare` sweeps (empty: the default only)
    study_unless: tuple = ()  # (parameter, value): where a configuration has it, only the first study value runs
    metavar: str | None = None

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")


# Shared by every scheduler: the face-buffer cache (seed §6.2).
CACHE_PARAMS = (
    Param("face_cache", str, "none", "face-buffer cache (seed §6.2)", choices=("none", "hash"), study=("none", "hash")),
    Param("cache_size", int, 256, "entries of the hash table (rounded up to a power of two)", metavar="N"),
)


@dataclasses.dataclass
class Work:
    """What one trace did, per work unit (a ray, a visible face, a tile set): cell steps and pixels."""

    unit: str                      # e.g. "work-item (one ray)"
    cell_steps: np.ndarray
    pixels: np.ndarray
    launches: int
    extras: dict = dataclasses.field(default_factory=dict)   # the scheduler's own figures

    @classmethod
    def empty(cls, unit: str = "") -> Work:
        return cls(unit, np.zeros(0, np.int32), np.zeros(0, np.int32), 0)


@dataclasses.dataclass(frozen=True)
class FrameShape:
    """What a band's memory depends on, as the band budget knows it before the band's scan."""

    width: int
    rows: int
    frame_height: int
    visible_faces: int
    is_cpu: bool = True
    compute_units: int = 1

    @classmethod
    def of(cls, camera, visible_faces: int, device) -> FrameShape:
        """The shape of CAMERA's frame (or band) with VISIBLE_FACES on DEVICE (a vfray.device.Device)."""
        return cls(camera.width, camera.height, camera.frame_height, int(visible_faces), device.is_cpu,
                   device.compute_units)


@dataclasses.dataclass(frozen=True)
class Footprint:
    """The bytes a scheduler's own buffers add to a band (device and host together), beyond the pipeline's
    pixels, fragments and visible faces: per fragment (ray segment), per visible face, and fixed (buffers of a
    set size, host scratch). The band budget (vfray.blocks) asks every band's scheduler for it."""

    per_fragment: int = 0
    per_face: int = 0
    fixed: int = 0


class Scheduler(Protocol):
    """What the renderer, the command line and the study call on a scheduler."""

    name: ClassVar[str]
    PARAMS: ClassVar[tuple]
    params: dict

    def programs(self, traits) -> list[tuple[str, dict]]:
        """(source, defines) of every program this scheduler launches with TRAITS (vfray.frame.BuildTraits: the
        device and the pipeline's defines), to build them before timing."""

    def trace(self, frame) -> Work:
        """Launch the traversal of every visible set through `frame`; return the work each unit did."""

    def statistics(self, work: Work, frame) -> dict:
        """The frame's `scheduler_stats`, built from WORK (and the cache counters)."""

    def label(self) -> str:
        """Short configuration name: the scheduler, `+hash` with the cache, other non-default parameters."""

    def footprint(self, shape: FrameShape) -> Footprint:
        """The memory this scheduler's own buffers add to a band of SHAPE (the band budget asks it)."""


PROTOCOL_METHODS = ("programs", "trace", "statistics", "label", "footprint")


class SchedulerBase:
    """Parameter checking, statistics and the face-buffer cache plumbing shared by every scheduler."""

    name: ClassVar[str] = ""
    PARAMS: ClassVar[tuple] = ()

    def __init__(self, **params):
        spec = self.all_params()
        unknown = sorted(set(params) - set(spec))
        if unknown:
            raise UsageError(f"unknown option(s) {', '.join(unknown)} for scheduler '{self.name}'",
                             f"valid: {', '.join(sorted(spec))}")
        self.params = {}
        for key, p in spec.items():
            value = params.get(key, p.default)
            if value is not None:
                try:
                    value = p.type(value)
                except (TypeError, ValueError):
                    raise UsageError(f"option {key} of scheduler '{self.name}' must be {p.type.__name__}",
                                     repr(value)) from None
            if p.choices and value not in p.choices:
                what = "face cache" if key == "face_cache" else f"{key} of scheduler '{self.name}'"
                raise UsageError(f"unknown {what} '{value}'", f"valid: {', '.join(map(str, p.choices))}")
            self.params[key] = value
        size = self.params["cache_size"]
        if not 1 <= size <= 1 << 16:
            raise UsageError("cache_size must lie in 1..65536", str(size))
        self.cache_log2 = max(1, (size - 1).bit_length())

    @classmethod
    def all_params(cls) -> dict[str, Param]:
        return {p.name: p for p in (*CACHE_PARAMS, *cls.PARAMS)}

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
        spec = self.all_params()
        out = f"{self.name}+{self.params['face_cache']}" if self.cached else self.name
        rest = [f"{k}={v}" for k, v in self.params.items() if k != "face_cache" and v != spec[k].default]
        return out + (f"[{','.join(rest)}]" if rest else "")

    def footprint(self, shape: FrameShape) -> Footprint:
        """Nothing beyond the pipeline's buffers (each scheduler states its own)."""
        return Footprint()

    def statistics(self, work: Work, frame) -> dict:
        return {"cell_steps": int(np.asarray(work.cell_steps).sum(dtype=np.int64)), "launches": work.launches,
                "work_unit": work.unit,
                "work_per_item": {"cell_steps": summarize(work.cell_steps), "pixels": summarize(work.pixels)},
                **work.extras, **self.cache_stats(frame)}

    # -- face-buffer cache plumbing shared by the entry kernels ---------------
    def cache_args(self, frame, tables: int = 1) -> tuple:
        """__local (key, tag, plane, grad) arrays for `tables` hash tables, plus the hit/miss counters."""
        if not self.cached:
            return ()
        import pyopencl as cl

        e = self.cache_entries * tables
        v4 = frame.mesh.host.precision.vec4_bytes   # plane and gradient: real4 (cl/vf_real.h)
        need = e * (4 + 4 + v4 + v4)
        if need > frame.device.local_mem_bytes:
            raise DeviceError(f"face-buffer cache needs {need} bytes of local memory, the device has "
                              f"{frame.device.local_mem_bytes}", "lower --cache-size or --group")
        return (cl.LocalMemory(4 * e), cl.LocalMemory(4 * e), cl.LocalMemory(v4 * e), cl.LocalMemory(v4 * e),
                frame.counter("cache", 2))

    def cache_stats(self, frame) -> dict:
        hm = frame.read_counter("cache", 2) if self.cached else None
        if hm is None:
            return {}
        total = int(hm[0]) + int(hm[1])
        return {"cache_hits": int(hm[0]), "cache_misses": int(hm[1]), "cache_hit_rate": hm[0] / total if total else 0.0}

    @staticmethod
    def read_work(frame, buf, n: int) -> np.ndarray:
        """Per-work-unit int32 counts written by the traversal kernel."""
        out = np.empty(n, np.int32)
        if n:
            frame.read("readback", out, buf)
        return out


REGISTRY: dict[str, type] = {}
# The scheduler a frame uses when none is named: written here only (vfray.options.RenderOptions, the command
# line's --scheduler and vfray.pipeline.render_prepared take it from here).
DEFAULT = "auto"
AUTO = "auto"   # picks one of the others per band (schedulers/auto.py): the study and the sweeps skip it


def param_table(cls) -> str:
    """The markdown parameter table of CLS, as its docstring shows it."""
    rows = ["| parameter | default | meaning |", "|---|---|---|"]
    for p in cls.all_params().values():
        choices = f" ({' / '.join(map(str, p.choices))})" if p.choices else ""
        rows.append(f"| {p.name} | {p.default} | {p.help}{choices} |")
    return "\n".join(rows)


def register(cls):
    """Class decorator: check CLS against the Protocol, add it to the registry,
    append its parameter table to its docstring."""
    missing = [m for m in PROTOCOL_METHODS if not callable(getattr(cls, m, None))]
    if missing:
        raise TypeError(f"scheduler class {cls.__name__} does not implement {', '.join(missing)} "
                        "(the Scheduler protocol in vfray.schedulers.base)")
    if not getattr(cls, "name", "") or not isinstance(cls.name, str):
        raise TypeError(f"scheduler class {cls.__name__} has no name")
    if cls.name in REGISTRY:
        raise ValueError(f"scheduler name '{cls.name}' is taken")
    params = getattr(cls, "PARAMS", None)
    if not isinstance(params, tuple) or not all(isinstance(p, Param) for p in params):
        raise TypeError(f"scheduler class {cls.__name__}: PARAMS must be a tuple of Param")
    for p in cls.all_params().values():  # one flag per name on the command line: one type per name
        for other in REGISTRY.values():
            q = other.all_params().get(p.name)
            if q is not None and q.type is not p.type:
                raise TypeError(f"parameter {p.name} is {p.type.__name__} in '{cls.name}' but {q.type.__name__} "
                                f"in '{other.name}'")
    table = "\n".join("    " + row for row in param_table(cls).splitlines())
    cls.__doc__ = f"{(cls.__doc__ or '').rstrip()}\n\n{table}\n"
    REGISTRY[cls.name] = cls
    return cls


def names() -> list[str]:
    return sorted(REGISTRY)


def distributors() -> list[str]:
    """The schedulers that distribute the work themselves: every name but `auto`, which picks one of them."""
    return [n for n in names() if n != AUTO]


def create(name: str, **params):
    if name not in REGISTRY:
        raise UsageError(f"unknown scheduler '{name}'", f"valid: {', '.join(names())}")
    return REGISTRY[name](**params)


def all_params() -> dict[str, list[tuple[str, Param]]]:
    """Every parameter name of the registry -> [(scheduler, Param)], in a stable order (the cache's first)."""
    out: dict = {}
    for n in names():
        for p in REGISTRY[n].all_params().values():
            out.setdefault(p.name, []).append((n, p))
    return out


def configurations(schedulers=None, **fixed) -> list[tuple[str, dict]]:
    """(name, params) of every configuration the study runs: each scheduler with every combination of its
    parameters' `study` values; FIXED parameters (given by the caller) replace a parameter's sweep where the
    scheduler takes it."""
    import itertools

    out = []
    for n in schedulers or distributors():
        spec = create(n).all_params()  # unknown names raise UsageError here
        axes = []
        for p in spec.values():
            if p.name in fixed:
                axes.append([(p.name, fixed[p.name])])
            elif p.study:
                axes.append([(p.name, v) for v in p.study])
        for combo in itertools.product(*axes):
            conf = dict(combo)
            # a sweep that means nothing beside another parameter's value (packets beside the face cache) runs once
            if any(spec[k].study_unless and conf.get(spec[k].study_unless[0]) == spec[k].study_unless[1]
                   and k not in fixed and v != spec[k].study[0] for k, v in conf.items()):
                continue
            out.append((n, conf))
    return out


def describe() -> str:
    """Text for `--scheduler help`: each scheduler's summary line and parameter table."""
    out = []
    for n in names():
        cls = REGISTRY[n]
        out.append(f"{n}: {(cls.__doc__ or '').strip().splitlines()[0]}")
        if n == AUTO:
            out.append("    (its parameters: those of the scheduler it picks, listed below)")
            continue
        for p in cls.all_params().values():
            choices = f" ({' | '.join(map(str, p.choices))})" if p.choices else ""
            out.append(f"    {p.name + '=' + str(p.default):<16} {p.help}{choices}")
    return "\n".join(out)
