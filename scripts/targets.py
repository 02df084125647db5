"""The performance targets side by side (docs/results.md, "One walk under every scheduler"): every scheduler on
the paper-z views, Blunt Fin oblique, iso and iso at 30 degrees, cube-1m at 1024^2, in one process with the
configurations interleaved per round (ROUNDS x REPEAT timed renders after a warm-up; medians), then Blunt Fin
paper-z with shading, an isosurface and a clip against the plain frame.

    scripts/targets [ROUNDS [REPEAT [DATASETS]]]     (default 3 2 blunt_fin,lox_post,combustor,cube-1m)"""

import statistics
import sys
import time
import warnings

from vfray import datasets as D
from vfray import look
from vfray import schedulers as S
from vfray.camera import Camera
from vfray.device import open_device
from vfray.options import RenderOptions
from vfray.pipeline import Pipeline
from vfray.study.pinned import pinned_tf

SCHEDULERS = ["ray", "tile", "face", "pixlist", "auto"]
# Blunt Fin oblique: the view the ParaView comparison of docs/results.md used
OBLIQUE = dict(eye=(11.6, -8.3, 13.3), center=(3.2869, 4.1728, 2.8621), up=(0, 0, 1), width=512, height=512, ortho=7.0)


def cameras(key, mesh) -> dict:
    if key == "cube-1m":
        return {"fixed 1024": D.camera(key, mesh.bounds, 1024)}
    out = {"paper-z 512": D.with_view(D.get(key), "paper-z").view.camera(mesh.bounds, 512)}
    if key == "blunt_fin":
        out.update({"oblique 512": Camera(**OBLIQUE), "iso 512": Camera.view(mesh, "iso", 512, 512),
                    "iso fov30 512": Camera.view(mesh, "iso", 512, 512, fov=30.0)})
    return out


def timed(pipe, cam, tf, rounds, repeat, names, before=None) -> dict:
    """name -> (traverse median, total median, last stats); BEFORE(name) runs before each of its renders."""
    runs = {n: ([], []) for n in names}
    last = {}
    for r in range(rounds + 1):   # round 0: the builds and a warm-up
        for n in names:
            if before:
                before(n)
            for _ in range(1 if r == 0 else repeat):
                st = pipe.render(cam, tf, S.create(names[n] if isinstance(names, dict) else n)).stats
                if r:
                    runs[n][0].append(st["timings_s"]["traverse"])
                    runs[n][1].append(st["timings_s"]["total"])
                    last[n] = st
    return {n: (statistics.median(a), statistics.median(b), last[n]) for n, (a, b) in runs.items()}


def features(mesh, tf, cam):
    """Blunt Fin paper-z with the light and cuts against the plain frame (under auto)."""
    lo, hi = mesh.scalar_range
    x = float(0.5 * (mesh.bounds[0][0] + mesh.bounds[1][0]))
    iso = dict(shade=True, iso=(lo + 0.4 * (hi - lo),), iso_opacity=0.5)
    return {"plain": RenderOptions.of(), "shade": RenderOptions.of(shade=True), "shade+iso": RenderOptions.of(**iso),
            "shade+iso+clip": RenderOptions.of(**iso, clip=[(1.0, 0.0, 0.0, x)])}


def main(argv) -> None:
    warnings.simplefilter("ignore")   # the datasets' load-time notes
    rounds = int(argv[0]) if argv else 3
    repeat = int(argv[1]) if len(argv) > 1 else 2
    keys = argv[2].split(",") if len(argv) > 2 else ["blunt_fin", "lox_post", "combustor", "cube-1m"]
    dev = open_device(None)
    print(f"device {dev.name}; load {open('/proc/loadavg').read().split()[:3]}; {time.strftime('%H:%M:%S')}",
          flush=True)
    for key in keys:
        mesh = D.load_prepared(key)
        tf = pinned_tf(mesh)
        pipe = Pipeline(mesh, dev)
        for view, cam in cameras(key, mesh).items():
            out = timed(pipe, cam, tf, rounds, repeat, SCHEDULERS)
            best, bestf = min(v[0] for v in out.values()), min(v[1] for v in out.values())
            for n, (t, f, st) in out.items():
                used = f"auto({st['scheduler_stats'].get('scheduler')})" if n == "auto" else n
                print(f"{key:10s} {view:14s} {used:14s} traverse {t * 1e3:8.1f} ms x{t / best:4.2f}  frame "
                      f"{f * 1e3:8.1f} ms x{f / bestf:4.2f}  {st['cell_steps'] / t / 1e6:6.1f} Msteps/s  "
                      f"lost {st['lost_rays']}", flush=True)
        if key == "blunt_fin":
            variants = features(mesh, tf, cameras(key, mesh)["paper-z 512"])

            def use(name):
                o = variants[name]
                pipe.set_look(o.clip_planes(), o.shade_params(), look.iso_table(o.iso, tf, o.iso_color, o.iso_opacity))

            out = timed(pipe, cameras(key, mesh)["paper-z 512"], tf, rounds, repeat, dict.fromkeys(variants, "auto"),
                        use)
            pipe.set_look()
            t0, f0 = out["plain"][0], out["plain"][1]
            for n, (t, f, _st) in out.items():
                print(f"{key:10s} paper-z 512    auto {n:15s} traverse {t * 1e3:7.1f} ms x{t / t0:4.2f}  frame "
                      f"{f * 1e3:7.1f} ms x{f / f0:4.2f}", flush=True)
    print(f"load {open('/proc/loadavg').read().split()[:3]}; {time.strftime('%H:%M:%S')}")


if __name__ == "__main__":
    main(sys.argv[1:])
