"""`auto` (the default): the scheduler the study measured fastest for the device and the frame, by one rule.

The rule (`pick`) is the only place that knows which distributor suits which device.  Its figures come from
the study (docs/results.md, "Which scheduler `auto` picks"): on Intel's OpenCL CPU runtime every scheduler runs
the same packet walk (cl/vf_packet.h), and `tile` was within 1.10x of the fastest on the `paper-z` views of
Blunt Fin, LOX Post and the combustor and on `cube-1m` at 1024² (1.02 / 1.01 / 1.07 / 1.10), holding no per-ray
buffers: it keeps a 16384² frame within `--max-memory 1.5G` (1.45 GB), where the ray-list schedulers `ray` and
`pixlist` overshot it by 1-3 % (tests/test_blocks.py).  `pixlist` is the faster one in perspective (1.42x
`tile` at a 30° field of view: docs/results.md says why); the rule takes it once its lists are budgeted in
full.  A frame with fewer tile sets than four times the device's compute units (32² and 64² on
two) is a millisecond's work: there `face`, whose runs of visible faces spread over every core, was the
fastest, by 0.1-0.3 ms.  PoCL runs the same packet kernels; it is assumed to follow Intel's runtime (it
cannot build on the machine the study ran on).  No GPU was measured: the rule assumes `ray`, one ray per
work-item with the list built on the device, the seed's one-pixel-per-thread distribution (VFRay-CPU-GPU,
faster on its GPU than one visible face per thread at every size: seed §7.2, Table 2) without a host list
to copy.
"""

from __future__ import annotations

from .base import REGISTRY, FrameShape, SchedulerBase, create, register

# Parameters that only one scheduler takes choose it: `tiles=4` keeps meaning `tile` with 4 x 4 tiles.
OWN_PARAMS = {"tiles": "tile", "sets": "tile"}
SMALL_FRAME_SETS_PER_UNIT = 4   # tile sets per compute unit below which `face` keeps every core busy


def tile_sets(shape: FrameShape, tiles: int = 0, sets: int = 0) -> int:
    """The tile sets `tile` would cut a band of SHAPE into (schedulers/tile.py: R x R over the frame)."""
    R = tiles or max(1, shape.width // 32)
    return sets or max(1, R * R * shape.rows // max(shape.frame_height, 1))


def pick(shape: FrameShape, params: dict, is_gpu: bool) -> tuple[str, str]:
    """(scheduler name, why) for a band of SHAPE with the given (non-default) PARAMS on a GPU or a CPU."""
    for key, name in OWN_PARAMS.items():
        if params.get(key):
            return name, f"`{key}` is a parameter of `{name}` only"
    if is_gpu:
        return "ray", "a GPU (not measured here): one ray per work-item, as the seed's VFRay-CPU-GPU"
    n = tile_sets(shape)
    if n < SMALL_FRAME_SETS_PER_UNIT * shape.compute_units:
        return "face", (f"a CPU, a small frame: {n} tile set(s) for {shape.compute_units} compute units; "
                        "runs of visible faces keep every core busy")
    return "tile", "a CPU: within 1.1x of the fastest, and within any --max-memory (docs/results.md)"


@register
class AutoScheduler(SchedulerBase):
    """The fastest scheduler for the device and the frame, by the study's rule (`tile` on a CPU, `ray` on a GPU).

    Each band is traced by the scheduler `pick` names; parameters go to it (`tiles=` or `sets=` choose
    `tile`).  `--stats` and the summary line name the one used: `auto(tile)`."""

    name = "auto"
    PARAMS = ()   # every other scheduler's (all_params below): they pass to the one picked

    @classmethod
    def all_params(cls):
        out = {}
        for other in REGISTRY.values():
            if other is not cls:
                out.update(other.all_params())
        return out

    def __init__(self, **params):
        super().__init__(**params)
        self.used = None   # the scheduler the last band was traced with

    def _given(self) -> dict:
        spec = self.all_params()
        return {k: v for k, v in self.params.items() if v != spec[k].default}

    def chosen(self, shape: FrameShape, is_gpu: bool):
        """The scheduler object for a band of SHAPE, with the parameters it takes."""
        name, _why = pick(shape, self._given(), is_gpu)
        own = REGISTRY[name].all_params()
        return create(name, **{k: v for k, v in self._given().items() if k in own})

    def explain(self, device) -> str:
        """What `auto` picks on DEVICE (a vfray.device.Device) for a 1024² frame and a 64² one, and why."""
        lines = []
        for size in (1024, 64):
            shape = FrameShape(size, size, size, 0, device.is_cpu, device.compute_units)
            name, why = pick(shape, self._given(), not device.is_cpu)
            lines.append(f"    {size}x{size} on {device.name}: {name} ({why})")
        return "\n".join(lines)

    def _for_frame(self, frame):
        shape = FrameShape.of(frame.camera, len(frame.visible), frame.device)
        return self.chosen(shape, not frame.device.is_cpu)

    def programs(self, traits):
        out = []
        for shape in (FrameShape(1024, 1024, 1024, 0, traits.device.is_cpu, traits.device.compute_units),
                      FrameShape(64, 64, 64, 0, traits.device.is_cpu, traits.device.compute_units)):
            for prog in self.chosen(shape, not traits.device.is_cpu).programs(traits):
                if prog not in out:
                    out.append(prog)
        return out

    def footprint(self, shape):
        return self.chosen(shape, not shape.is_cpu).footprint(shape)

    def trace(self, frame):
        sched = self._for_frame(frame)
        self.used = sched
        work = sched.trace(frame)
        work.extras["scheduler"] = sched.name
        return work

    def statistics(self, work, frame):
        return (self.used or self._for_frame(frame)).statistics(work, frame)

    def label(self) -> str:
        inner = self.used.label() if self.used is not None else ""
        return f"auto({inner})" if inner else "auto"
