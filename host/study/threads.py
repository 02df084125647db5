"""How a measuring tool runs an OpenCL CPU runtime on N threads, and the CPU clock it converts seconds with.

A runtime's thread count is fixed when its platform opens, so a tool that wants N threads sets every known
runtime's variable before the first platform query (in its own process or a child's) and then names the one
the device it opened reads. PoCL reads POCL_MAX_PTHREAD_COUNT; Intel's CPU runtime reads DPCPP_CPU_NUM_CUS
("1: all work-groups run sequentially on one thread", Intel's oneAPI guide, "Control Binary Execution on
Multiple CPU Cores"). Neither changes the compute units the device reports: Intel's still reports every core.
"""

from __future__ import annotations

import pathlib
import re

from .. import runtimes
from ..device import is_intel_cpu, is_pocl

THREAD_VARS = {"PoCL": "POCL_MAX_PTHREAD_COUNT", "Intel's CPU runtime": "DPCPP_CPU_NUM_CUS"}


def thread_env(n: int) -> dict:
    """The environment that limits every known CPU runtime to N threads (set it before the platform opens)."""
    return {var: str(n) for var in THREAD_VARS.values()}


def thread_var(dev) -> tuple[str, str] | None:
    """(the runtime's name, the variable it reads for its thread count) for DEV, or None where vfray knows none
    (a GPU, or a CPU runtime with no thread control)."""
    if is_pocl(dev):
        return "PoCL", THREAD_VARS["PoCL"]
    if is_intel_cpu(dev):
        return "Intel's CPU runtime", THREAD_VARS["Intel's CPU runtime"]
    return None


def thread_method(dev, n: int) -> str:
    """How DEV was limited to N threads, in words for a tool's output."""
    known = thread_var(dev)
    if known is None:
        return f"not limited ({dev.platform.name.strip()} has no thread control vfray knows)"
    return f"{known[1]}={n} ({known[0]})"


def cpu_clock() -> tuple[float | None, str]:
    """(the CPU's clock in GHz, where it came from): the nominal clock where the system states it (cpufreq's
    base_frequency, else '@ x GHz' in the CPU's name), else cpufreq's maximum, else /proc/cpuinfo's current
    'cpu MHz' (a virtual machine's only figure); (None, why) where nothing states one."""
    freq = pathlib.Path("/sys/devices/system/cpu/cpu0/cpufreq")
    fields = runtimes.cpuinfo()
    base = _khz(freq / "base_frequency")
    if base:
        return base / 1e6, str(freq / "base_frequency")
    m = re.search(r"@\s*([\d.]+)\s*GHz", fields.get("model name", ""))
    if m:
        return float(m.group(1)), "'@ x GHz' in /proc/cpuinfo's model name"
    top = _khz(freq / "cpuinfo_max_freq")
    if top:
        return top / 1e6, str(freq / "cpuinfo_max_freq")
    try:
        return float(fields["cpu MHz"]) / 1e3, "/proc/cpuinfo 'cpu MHz' (the clock now)"
    except (KeyError, ValueError):
        return None, "no clock found (no cpufreq, no 'cpu MHz'): pass --ghz"


def _khz(path: pathlib.Path) -> int | None:
    try:
        return int(path.read_text())
    except (OSError, ValueError):
        return None
