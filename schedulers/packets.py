"""The packet walk's host side (cl/vf_packet.h): its width, its build defines, and the `packet` parameter every
scheduler takes, since every scheduler's kernel runs its rays on it."""

from __future__ import annotations

from .base import Param

PACKET_RAYS = 4   # rays per lane of a ray-list work-item: a lane whose ray ends takes the next (cl/vf_trace.cl)
PACKET_PARAM = Param("packet", int, 0, "rays walked side by side per work-item, one SIMD lane each (0: the device's "
                     "choice, vfray.device.Device.packet_width; 1: one ray per work-item)", metavar="W",
                     choices=(0, 1, 4, 8, 16), study=(1, 8, 16), study_unless=("face_cache", "hash"))


def packet_width(sched, traits) -> int:
    """Lanes of the packets (cl/vf_packet.h) for SCHED's programs built with TRAITS (vfray.frame.BuildTraits): the
    scheduler's `packet`, else the device's; 1 where the packet walk does not apply (the face-buffer cache,
    float64, cell data)."""
    if sched.cached or any(traits.has(k) for k in ("VF_DOUBLE", "VF_CELL_DATA")):
        return 1
    return sched.params["packet"] or traits.device.packet_width()


def packet_defines(sched, traits, rays_per_item: bool = False) -> dict:
    """The entry kernel's build defines: the cache's, or the packet's width and memory reads (and, for the
    ray-list kernel, RAYS_PER_ITEM: its rays per work-item)."""
    w = packet_width(sched, traits)
    if w == 1:
        return sched.cache_defines()
    gather = {"VF_GATHER_AVX512": True} if w == 16 and traits.device.packet_gather() else {}
    rays = {"VF_PACKET_RAYS": w * PACKET_RAYS} if rays_per_item else {}
    return {"VF_PACKET": w, **rays, **gather}


def trace_defines(sched, traits) -> dict:
    """trace_rays' build defines (cl/vf_trace.cl): packet_defines with its rays per work-item."""
    return packet_defines(sched, traits, rays_per_item=True)
