"""OpenCL device selection (`--device SPEC`, PYOPENCL_CTX) and the few device predicates the host needs."""

from __future__ import annotations

import dataclasses
import os

from . import runtimes
from .errors import DeviceError

POCL_HINT = "install PoCL for a CPU device: pip install pocl-binary-distribution"


def _cl():
    try:
        import pyopencl as cl
    except ImportError as exc:  # pragma: no cover - install problem
        raise DeviceError(f"pyopencl is not installed: {exc}", "pip install pyopencl") from exc
    return cl


def platforms():
    """The OpenCL platforms in a stable order: as the ICD loader lists them, except that the Intel CPU platform
    vfray wired in itself (vfray.runtimes) comes last, so `0:0` means what it meant without it."""
    cl = _cl()
    try:
        plats = cl.get_platforms()
    except cl.Error as exc:
        raise DeviceError(f"no OpenCL platform found ({exc}); {POCL_HINT}") from exc
    return sorted(plats, key=runtimes.is_wired_platform)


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


def is_intel_cpu(dev) -> bool:
    """Whether DEV is Intel's OpenCL CPU runtime (its platform, `Intel(R) OpenCL`, and a CPU device)."""
    return dev.platform.name.strip().lower() == runtimes.INTEL_PLATFORM and is_cpu(dev)


def is_cpu(dev) -> bool:
    return bool(dev.type & _cl().device_type.CPU)


def is_gpu(dev) -> bool:
    return bool(dev.type & _cl().device_type.GPU)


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


def builds(dev) -> tuple[bool, str]:
    """(whether DEV builds vfray's kernels, the reason in one line if not): vfray.runtimes' cached probe."""
    return runtimes.probe(dev)


def default_cpu(devices=None):
    """The CPU runtime chosen where no SPEC is given: PoCL if it builds, else the first other CPU device that
    builds (Intel's CPU runtime); None where no CPU device builds."""
    devices = list_devices() if devices is None else devices
    cpus = [d for _s, _p, d in devices if is_cpu(d)]
    for dev in sorted(cpus, key=lambda d: not is_pocl(d)):
        if builds(dev)[0]:
            return dev
    return None


def cpu_spec() -> str | None:
    """`default_cpu`'s `P:D` SPEC (the test suite's device where PYOPENCL_CTX is unset), or None."""
    devices = list_devices()
    dev = default_cpu(devices)
    return next((s for s, _p, d in devices if dev is not None and d.int_ptr == dev.int_ptr), None)


def suite_spec() -> str | None:
    """The test suite's device: $PYOPENCL_CTX if set, else `cpu_spec` (a CPU runtime that builds, PoCL
    first); None where neither gives one."""
    return os.environ.get("PYOPENCL_CTX") or cpu_spec()


def find_device(spec: str | None = None):
    """Resolve SPEC: `P:D` or `P` indices, or a case-insensitive substring of a platform name (tried first:
    `intel` is Intel's platform, never PoCL's `pthread-Intel(R) Xeon` device) or else of a device name.

    Without SPEC: $PYOPENCL_CTX if set, else a GPU that builds, else PoCL if it builds, else another CPU
    runtime that builds (Intel's), else the first device (whose build then says why it cannot)."""
    spec = spec if spec not in (None, "") else os.environ.get("PYOPENCL_CTX") or None
    devices = list_devices()
    if not devices:
        raise DeviceError(f"no OpenCL device found; {POCL_HINT}")
    listing = "; ".join(f"{s} {describe(d)}" for s, _, d in devices)
    if spec is None:
        gpu = next((d for _s, _p, d in devices if is_gpu(d) and builds(d)[0]), None)
        return gpu or default_cpu(devices) or devices[0][2]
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
        if needle in plat.name.lower() or (needle == "pocl" and is_pocl(dev)):
            return dev
    for s, plat, dev in devices:
        if needle in dev.name.lower():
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
        return is_cpu(self.device)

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

    def simd_width(self) -> int:
        """Float lanes of the device's SIMD unit: the native float vector width it reports (Intel's CPU runtime
        reports a preferred width of 1 and its native 16 with AVX-512; PoCL both), else, on an x86-64 CPU
        that reports neither, its widest vector feature; 1 where nothing says more."""
        d = self.device
        width = max(int(d.native_vector_width_float), int(d.preferred_vector_width_float))
        if width <= 1 and self.is_cpu:
            flags = set(runtimes.cpu_signature().partition("flags=")[2].split("|")[0].split())
            width = 16 if "avx512f" in flags else 8 if "avx" in flags else 4 if "sse2" in flags else 1
        return width

    def packet_width(self) -> int:
        """Rays one work-item walks side by side, one SIMD lane each (cl/vf_packet.h): on a CPU its SIMD
        width (16 with AVX-512, else 8: one work-item is otherwise one lane there); 1 on a GPU, which already
        runs a work-item per lane."""
        if not self.is_cpu:
            return 1
        return 16 if self.simd_width() >= 16 else 8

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
