"""The performance targets side by side (docs/results.md, "One walk under every scheduler"): every scheduler on
the paper-z views, Blunt Fin oblique, iso and iso at 30 degrees, cube-1m at 1024^2, in one process with the
configurations interleaved per round (ROUNDS x REPEAT timed renders after a warm-up; medians), then Blunt Fin
paper-z with shading, an isosurface and a clip against the plain frame.

    scripts/targets [ROUNDS [REPEAT [DATASETS]]]     (default 3 2 blunt_fin,lox_post,combustor,cube-1m)"""
import statistics
import sys
import time
import warnings

warnings.simplefilter("ignore")
import numpy as np

import vfray.look as look
from vfray import datasets as D
from vfray import schedulers as S
from vfray.camera import Camera
from vfray.device import open_device
from vfray.options import RenderOptions
from vfray.pipeline import Pipeline
from vfray.study.pinned import pinned_tf

rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
repeat = int(sys.argv[2]) if len(sys.argv) > 2 else 2
which = sys.argv[3].split(",") if len(sys.argv) > 3 else None
dev = open_device(None)
CONF = ["ray", "tile", "face", "pixlist", "auto"]
def cams(key, mesh):
    lo, hi = mesh.bounds; c = 0.5 * (lo + hi); r = float(np.linalg.norm(hi - lo))
    out = {}
    if key == "cube-1m":
        out["fixed 1024"] = D.camera(key, mesh.bounds, 1024)
    else:
        out["paper-z 512"] = D.with_view(D.get(key), "paper-z").view.camera(mesh.bounds, 512)
    if key == "blunt_fin":
        out["oblique 512"] = Camera(eye=(11.6, -8.3, 13.3), center=(3.2869, 4.1728, 2.8621), up=(0, 0, 1), width=512, height=512, ortho=7.0)
        iso = Camera.view(mesh, "iso", 512, 512)
        out["iso 512"] = iso
        out["iso fov30 512"] = Camera.view(mesh, "iso", 512, 512, fov=30.0)
    return out
def run(pipe, cam, tf, names):
    res = {n: ([], []) for n in names}; st = {}
    for n in names:
        s = S.create(n); pipe.warm_build(s); pipe.render(cam, tf, s)
    for _ in range(rounds):
        for n in names:
            for _ in range(repeat):
                r = pipe.render(cam, tf, S.create(n)).stats
                res[n][0].append(r["timings_s"]["traverse"]); res[n][1].append(r["timings_s"]["total"]); st[n] = r
    return {n: (statistics.median(a), statistics.median(b), st[n]) for n, (a, b) in res.items()}
print(f"device {dev.name}; load {open('/proc/loadavg').read().split()[:3]}; {time.strftime('%H:%M:%S')}", flush=True)
for key in ("blunt_fin", "lox_post", "combustor", "cube-1m"):
    if which and key not in which: continue
    mesh = D.load_prepared(key); tf = pinned_tf(mesh); pipe = Pipeline(mesh, dev)
    for cn, cam in cams(key, mesh).items():
        out = run(pipe, cam, tf, CONF)
        best = min(v[0] for v in out.values()); bestf = min(v[1] for v in out.values())
        for n, (t, f, st) in out.items():
            sched = n + ("(" + st["scheduler_stats"].get("scheduler", "") + ")" if n == "auto" else "")
            print(f"{key:10s} {cn:14s} {sched:12s} traverse {t*1e3:8.1f} ms x{t/best:4.2f}  frame {f*1e3:8.1f} ms x{f/bestf:4.2f}  "
                  f"{st['cell_steps']/t/1e6:6.1f} Msteps/s lost {st['lost_rays']}", flush=True)
    if key == "blunt_fin":
        cam = cams(key, mesh)["paper-z 512"]
        lo_, hi_ = mesh.scalar_range; c = 0.5 * (mesh.bounds[0] + mesh.bounds[1])
        variants = {"plain": RenderOptions.of(), "shade": RenderOptions.of(shade=True),
                    "shade+iso": RenderOptions.of(shade=True, iso=(lo_ + 0.4 * (hi_ - lo_),), iso_opacity=0.5),
                    "shade+iso+clip": RenderOptions.of(shade=True, iso=(lo_ + 0.4 * (hi_ - lo_),), iso_opacity=0.5, clip=[(1.0, 0.0, 0.0, float(c[0]))])}
        res = {k: ([], []) for k in variants}
        for rnd in range(rounds + 1):
            for k, o in variants.items():
                pipe.set_look(o.clip_planes(), o.shade_params(), look.iso_table(o.iso, tf, o.iso_color, o.iso_opacity))
                if rnd == 0:
                    s = S.create("auto"); pipe.warm_build(s); pipe.render(cam, tf, s); continue
                for _ in range(repeat):
                    r = pipe.render(cam, tf, S.create("auto")).stats
                    res[k][0].append(r["timings_s"]["traverse"]); res[k][1].append(r["timings_s"]["total"])
        pipe.set_look()
        b0, f0 = statistics.median(res["plain"][0]), statistics.median(res["plain"][1])
        for k, (a, b) in res.items():
            print(f"{key:10s} paper-z 512    auto {k:15s} traverse {statistics.median(a)*1e3:7.1f} ms x{statistics.median(a)/b0:4.2f}  frame {statistics.median(b)*1e3:7.1f} ms x{statistics.median(b)/f0:4.2f}", flush=True)
print(f"load {open('/proc/loadavg').read().split()[:3]}; {time.strftime('%H:%M:%S')}")
