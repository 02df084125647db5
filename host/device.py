"""OpenCL device selection (`--device SPEC`, PYOPENCL_CTX) and the few device predicates the host needs."""

from __future__ import annotations

import dataclasses
import os

from .errors import DeviceError

POCL_HINT = "install PoCL for a CPU device: pip install pocl-binary-distribution"


def _cl():
    try:
        import pyopencl as cl
    except ImportError as exc:  # pragma: no cover - install problem
        raise DeviceError(f"pyopencl is not installed: {exc}", "pip install pyopencl") from exc
    return cl


def platforms():
    cl = _cl()
    try:
        return cl.get_platforms()
    except cl.Error as exc:
        raise DeviceError(f"no OpenCL platform found ({exc}); {POCL_HINT}") from exc


def list_devices() -> list[tuple[str, object, object]]:
    """Every (SPEC, platform, device) with SPEC in PYOPENCL_CTX style `P:D`."""
    out = []
    for p_i, plat in enumerate(platforms()):
        try:
            devs = plat.get_devices()
        except Exception:  # a platform with no devices raises on some ICDs
            continue
        for d_i, dev in enumerate(devs):
            out.append((f"{p_i}:{d_i}", plat, dev))
    return out


def is_pocl(dev) -> bool:
    """Whether DEV (a pyopencl device) belongs to PoCL, the Portable Computing Language platform."""
    plat = dev.platform.name.lower()
    return "portable computing language" in plat or "pocl" in plat


def has_fp64(dev) -> bool:
    """Whether DEV (a pyopencl device) runs float64 kernels (cl_khr_fp64, or double_fp_config set where
    OpenCL made it core): what `--precision double` needs (vfray.precision)."""
    try:
        config = int(dev.double_fp_config)
    except Exception:  # pyopencl raises LogicError where the query is not supported
        config = 0
    return config != 0 or "cl_khr_fp64" in dev.extensions.split()


def describe(dev) -> str:
    fp64 = ", fp64" if has_fp64(dev) else ""
    return f"{dev.name.strip()} [{dev.platform.name.strip()}, {dev.version.strip()}, {dev.max_compute_units} CU{fp64}]"


def find_device(spec: str | None = None):
    """Resolve SPEC: `P:D` or `P` indices, or a case-insensitive substring of the platform or device name.

    Without SPEC: $PYOPENCL_CTX if set, else PoCL if present, else the first device."""
    spec = spec if spec not in (None, "") else os.environ.get("PYOPENCL_CTX") or None
    devices = list_devices()
    if not devices:
        raise DeviceError(f"no OpenCL device found; {POCL_HINT}")
    listing = "; ".join(f"{s} {describe(d)}" for s, _, d in devices)
    if spec is None:
        for _s, _plat, dev in devices:
            if is_pocl(dev):
                return dev
        return devices[0][2]
    parts = spec.split(":")
    if all(p.strip().isdigit() for p in parts if p.strip()) and parts[0].strip():
        p_i = int(parts[0])
        d_i = int(parts[1]) if len(parts) > 1 and parts[1].strip() else 0
        for s, _, dev in devices:
            if s == f"{p_i}:{d_i}":
                return dev
        raise DeviceError(f"unknown device '{spec}'", f"available: {listing}")
    needle = spec.lower()
    for s, plat, dev in devices:
        if needle in dev.name.lower() or needle in plat.name.lower() or (needle == "pocl" and is_pocl(dev)):
            return dev
    raise DeviceError(f"unknown device '{spec}'", f"available: {listing}")


@dataclasses.dataclass
class Device:
    """A context and an in-order profiling queue on one device."""

    device: object
    context: object
    queue: object

    @property
    def name(self) -> str:
        return self.device.name.strip()

    @property
    def is_cpu(self) -> bool:
        cl = _cl()
        return bool(self.device.type & cl.device_type.CPU)

    @property
    def is_pocl(self) -> bool:
        return is_pocl(self.device)

    @property
    def compute_units(self) -> int:
        return int(self.device.max_compute_units)

    @property
    def local_mem_bytes(self) -> int:
        return int(self.device.local_mem_size)

    @property
    def global_mem_bytes(self) -> int:
        return int(self.device.global_mem_size)

    @property
    def max_alloc_bytes(self) -> int:
        return int(self.device.max_mem_alloc_size)

    @property
    def has_fp64(self) -> bool:
        return has_fp64(self.device)

    def packet_width(self) -> int:
        """Rays one work-item walks side by side, one SIMD lane each (cl/vf_packet.h): a CPU's float vector
        width (16 with AVX-512, 8 with AVX2; one work-item is otherwise one lane on PoCL); 1 on a GPU, which
        already runs a work-item per lane."""
        if not self.is_cpu:
            return 1
        return 16 if int(self.device.preferred_vector_width_float) >= 16 else 8

    def packet_gather(self) -> bool:
        """Whether 16-lane packets read memory with AVX-512's gather instruction (VF_GATHER_AVX512): PoCL
        compiling for an x86-64 CPU whose float vectors are 16 wide (its clang then targets AVX-512; the
        kernel checks __AVX512F__ and refuses to build otherwise)."""
        import platform

        return (self.is_pocl and self.is_cpu and platform.machine().lower() in ("x86_64", "amd64")
                and self.packet_width() == 16)

    def preferred_group_size(self) -> int:
        """Work-group size for 1-D ray kernels: the SIMD width multiple on GPUs, a small group on CPUs."""
        return 64 if self.is_cpu else 128

    def info(self) -> dict:
        d = self.device
        return {
            "name": self.name,
            "platform": d.platform.name.strip(),
            "platform_version": d.platform.version.strip(),
            "device_version": d.version.strip(),
            "driver_version": d.driver_version.strip(),
            "compute_units": self.compute_units,
            "global_mem_bytes": self.global_mem_bytes,
            "local_mem_bytes": self.local_mem_bytes,
            "fp64": self.has_fp64,
        }


_CACHE: dict = {}


def open_device(spec: str | None = None, *, sub_units: int | None = None) -> Device:
    """Open (and cache) a Device for SPEC. `sub_units=k` opens a sub-device of k compute units (device fission)."""
    cl = _cl()
    dev = find_device(spec)
    key = (dev.int_ptr, sub_units)
    if key in _CACHE:
        return _CACHE[key]
    if sub_units:
        try:
            subs = dev.create_sub_devices([cl.device_partition_property.BY_COUNTS, sub_units,
                                           cl.device_partition_property.BY_COUNTS_LIST_END])
        except Exception as exc:
            raise DeviceError(f"device fission to {sub_units} compute unit(s) is not supported ({exc})",
                              describe(dev)) from exc
        dev = subs[0]
    ctx = cl.Context([dev])
    queue = cl.CommandQueue(ctx, properties=cl.command_queue_properties.PROFILING_ENABLE)
    out = Device(dev, ctx, queue)
    _CACHE[key] = out
    return out


ALL = "all"   # --device all: every device of every platform (never matched as a name)


def open_devices(spec: str | None = None) -> list[Device]:
    """The devices of a comma-separated SPEC list (`vfray devices`' SPECs; `all`: every device of every
    platform). A SPEC named again opens one more in-order queue on the first one's context, so its mesh is
    uploaded once (vfray.pipeline.Pipeline.on_queue): how one CPU runs as two workers."""
    cl = _cl()
    if spec is None or "," not in spec and spec.strip().lower() != ALL:
        return [open_device(spec)]
    if spec.strip().lower() == ALL:
        devs = [d for _s, _p, d in list_devices()]
    else:
        names = [s.strip() for s in spec.split(",")]
        if not all(names):
            raise DeviceError("empty SPEC in the device list", spec)
        if ALL in (n.lower() for n in names):
            raise DeviceError("'all' stands alone: it is every device", spec)
        devs = [find_device(n) for n in names]
    out, seen = [], {}
    for dev in devs:
        first = seen.get(dev.int_ptr)
        if first is None:
            seen[dev.int_ptr] = first = open_device_of(dev)
            out.append(first)
        else:
            queue = cl.CommandQueue(first.context, properties=cl.command_queue_properties.PROFILING_ENABLE)
            out.append(Device(first.device, first.context, queue))
    return out


def open_device_of(dev) -> Device:
    """The cached Device (context and queue) of a pyopencl device."""
    for s, _p, d in list_devices():
        if d.int_ptr == dev.int_ptr:
            return open_device(s)
    raise DeviceError("device not found", dev.name)
