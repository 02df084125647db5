"""Which OpenCL CPU runtimes this machine has, and whether each builds: Intel's CPU runtime wired in before
the first platform query, and a small build probe per device, cached per machine.

PoCL's PyPI wheel (LLVM 14) cannot build for CPUs its LLVM does not know (AMD Zen 5: "unknown target CPU
'generic'"); Intel's OpenCL CPU runtime (`vfray[intel-cpu]`) can. Its wheel's ICD file names a placeholder
path, so the ICD loader never finds it by itself: `wire_intel_cpu` names the library in
`OCL_ICD_FILENAMES`, and marks that value as vfray's own (`VFRAY_WIRED_ICD`) so that child processes (pytest
workers, MPI ranks, the forked VTK reader) inherit it and a user's own loader variables are never touched.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import platform
import sys
import tempfile
import warnings

ICD_FILENAMES = "OCL_ICD_FILENAMES"
ICD_VENDORS = "OCL_ICD_VENDORS"
WIRED = "VFRAY_WIRED_ICD"          # the OCL_ICD_FILENAMES value vfray set itself
NO_WIRING = "VFRAY_NO_INTEL_CPU"   # set to 1: never wire Intel's runtime
PROBE_FAIL = "VFRAY_PROBE_FAIL"    # comma-separated names whose probe reports failure (tests, bootstrap checks)
INTEL_LIB = "libintelocl.so"
INTEL_PLATFORM = "intel(r) opencl"
EXTRA_HINT = "pip install 'vfray[intel-cpu]' (Intel's OpenCL CPU runtime) or use a GPU (--device)"


def intel_library() -> pathlib.Path | None:
    """Intel's CPU runtime library installed in this environment (the `intel-opencl-rt` wheel puts it in the
    environment's lib folder), or None."""
    import site

    for prefix in dict.fromkeys((sys.prefix, getattr(site, "USER_BASE", None) or "")):
        if prefix:
            lib = pathlib.Path(prefix) / "lib" / INTEL_LIB
            if lib.is_file():
                return lib
    return None


def wired() -> bool:
    """Whether OCL_ICD_FILENAMES holds the value vfray set (here or in a parent process)."""
    value = os.environ.get(ICD_FILENAMES)
    return bool(value) and value == os.environ.get(WIRED)


def wire_intel_cpu(environ=None) -> str | None:
    """Name Intel's CPU runtime in OCL_ICD_FILENAMES when it is installed and the user set neither loader
    variable; return the value set (or kept from a parent), else None. It must run before pyopencl's first
    platform query: the ICD loader reads the variable once."""
    env = os.environ if environ is None else environ
    if env.get(ICD_FILENAMES) and env.get(ICD_FILENAMES) == env.get(WIRED):
        return env[ICD_FILENAMES]
    if env.get(NO_WIRING, "") not in ("", "0") or env.get(ICD_FILENAMES) or env.get(ICD_VENDORS):
        return None
    lib = intel_library()
    if lib is None:
        return None
    env[ICD_FILENAMES] = env[WIRED] = str(lib)
    return str(lib)


def is_wired_platform(plat) -> bool:
    """Whether PLAT is the Intel platform vfray wired in (the loader lists it before every other)."""
    return wired() and plat.name.strip().lower() == INTEL_PLATFORM


# --------------------------------------------------------------------------------------------------------------
# the build probe
# --------------------------------------------------------------------------------------------------------------

PROBE_SOURCE = "__kernel void vfray_probe(__global float *a) { a[get_global_id(0)] = 1.0f; }"


def cpuinfo() -> dict:
    """The first processor's fields of /proc/cpuinfo ({} where there is none)."""
    fields = {}
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if not line.strip():
                    break   # the first processor is enough
                key, _, value = line.partition(":")
                fields[key.strip()] = value.strip()
    except OSError:
        pass
    return fields


def cpu_signature() -> str:
    """The CPU's vendor, family, model, stepping and feature flags (/proc/cpuinfo), else platform's words: a
    device named "AMD EPYC" says nothing of its generation, so a probe cached on one CPU is not trusted on
    another."""
    fields = cpuinfo()
    keep = ("vendor_id", "cpu family", "model", "stepping", "flags", "Features", "CPU implementer", "CPU part")
    text = "|".join(f"{k}={fields[k]}" for k in keep if k in fields)
    return text or f"{platform.machine()}|{platform.processor()}"


def cpu_words() -> str:
    """The CPU as a person reads it: model name, family and model (for the one-line error)."""
    fields = cpuinfo()
    name = fields.get("model name") or platform.processor() or platform.machine()
    if "cpu family" in fields:
        return f"{name}, family {fields['cpu family']} model {fields.get('model', '?')}"
    return name


def cache_dir() -> pathlib.Path:
    """vfray's folder in the user's cache ($XDG_CACHE_HOME, else ~/.cache)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "vfray"


def probe_key(dev) -> str:
    plat = dev.platform
    text = "\n".join((plat.name, plat.version, dev.name, dev.version, dev.driver_version, cpu_signature()))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _forced(dev) -> bool:
    names = [n.strip().lower() for n in os.environ.get(PROBE_FAIL, "").split(",") if n.strip()]
    plat = dev.platform.name.lower()
    pocl = "portable computing language" in plat
    return any(n in plat or n in dev.name.lower() or (n == "pocl" and pocl) for n in names)


def probe(dev) -> tuple[bool, str]:
    """(True, "") when DEV builds a tiny kernel, else (False, the reason in one line). Cached in the user's
    cache folder, keyed by the platform, the device and driver versions and the CPU (`cpu_signature`)."""
    if _forced(dev):
        return False, f"unknown target CPU (forced by ${PROBE_FAIL})"
    path = cache_dir() / "probes.json"
    key = probe_key(dev)
    try:
        cached = json.loads(path.read_text())
    except (OSError, ValueError):
        cached = {}
    if isinstance(cached.get(key), dict):
        return bool(cached[key].get("ok")), str(cached[key].get("why", ""))
    ok, why = _build_probe(dev)
    cached[key] = {"ok": ok, "why": why, "device": dev.name.strip(), "platform": dev.platform.name.strip()}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".probes.")
        with os.fdopen(fd, "w") as fh:
            json.dump(cached, fh, indent=1)
        os.replace(tmp, path)
    except OSError:
        pass   # a read-only cache costs one probe build per process, nothing more
    return ok, why


def _build_probe(dev) -> tuple[bool, str]:
    import pyopencl as cl

    try:
        ctx = cl.Context([dev])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", cl.CompilerWarning)
            cl.Program(ctx, PROBE_SOURCE).build()
    except Exception as exc:   # any failure to build means the device is unusable: say why in one line
        return False, build_failure(str(exc), dev)
    return True, ""


def unknown_cpu(log: str) -> bool:
    return "unknown target CPU" in log


def build_failure(log: str, dev) -> str:
    """One line for a build log: the known cause of PoCL's unknown-CPU failure with its remedy, else the first
    line of the log that says something."""
    if unknown_cpu(log):
        return unknown_cpu_message(dev)
    lines = [ln.strip() for ln in log.splitlines() if ln.strip() and "BUILD_PROGRAM_FAILURE" not in ln]
    return (lines[0] if lines else "the build failed")[:200]


def unknown_cpu_message(dev) -> str:
    """PoCL's LLVM does not know this CPU: name it, the cause and the remedy that fits this machine."""
    llvm = ""
    version = dev.platform.version
    if "LLVM" in version:
        llvm = " " + version[version.index("LLVM"):].split(",")[0].strip()
    x86 = platform.machine().lower() in ("x86_64", "amd64")
    remedy = EXTRA_HINT if x86 else "use a GPU (--device), or a PoCL built with a newer LLVM"
    return (f"{dev.platform.name.strip()} cannot build for this CPU ({cpu_words()}): its{llvm or ' LLVM'} "
            f"does not know it ('unknown target CPU'); {remedy}")


# At import, which vfray's package does first: the ICD loader reads its variables at pyopencl's first platform
# query, so the wiring must come before any.
wire_intel_cpu()
