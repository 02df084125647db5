"""One record of render options: everything a frame is rendered with besides the scene (mesh, camera, transfer
function). Built once, from keyword arguments (`RenderOptions.of`) or from the command line's flags
(`RenderOptions.from_args`), with the same checks and errors; carried whole to the pipeline and over MPI; and
turned back into the flags that reproduce it (`argv`).

Each field's metadata is its whole definition: its flag and argparse keywords (vfray.cli.grammar makes the
flags from them; a type named as a string is one of vfray.cli.args'), and the kernel define it switches on
(`defines`). A new render feature is a field here (its
flag, its define) and what the kernels do with the define."""

from __future__ import annotations

import dataclasses
import json
import numbers

from . import precision as precisions
from .errors import UsageError
from .image import aov_names
from .schedulers import DEFAULT as DEFAULT_SCHEDULER

SHADE_DEFAULTS = {"ambient": 0.1, "diffuse": 0.7, "specular": 0.2, "specular_power": 10.0}   # vtkVolumeProperty's


def _field(default, flag=None, define=None, group="render", **argparse):
    return dataclasses.field(default=default, metadata={"flag": flag, "define": define, "group": group,
                                                        "argparse": argparse})


@dataclasses.dataclass(frozen=True)
class RenderOptions:
    """What a frame is rendered with: the scheduler (by name) and its parameters, the precision, the memory
    budget and step bound, the AOVs, and the opaque surfaces and walls drawn in the volume."""

    scheduler: str = _field(DEFAULT_SCHEDULER, "--scheduler", group="scheduler", metavar="NAME",
                            help="work distributor (`--scheduler help` lists them)")
    params: tuple = ()   # the scheduler's parameters as sorted (name, value) pairs; flags from its registry
    precision: str | None = _field(None, "--precision", group="device", choices=precisions.CHOICES,
                                   help="the kernels' arithmetic: single (float32, default) or double (float64, "
                                        "needs cl_khr_fp64): for meshes whose smallest cells float32 cannot hold "
                                        "(a warning at load says so)")
    max_memory: int | None = _field(None, "--max-memory", group="output", metavar="SIZE",
                                    help="memory the render may hold, host and device together (e.g. 1.5G, 800M; "
                                         "default: what the process holds and 80%% of the host's free memory, and "
                                         "the device's where it is separate): frames that need more are rendered "
                                         "and written in row bands")
    max_steps: int | None = _field(None, "--max-steps", group="device", type="positive_int", metavar="N",
                                   help="step bound per ray segment (default: number of tets)")
    aov: tuple = _field((), "--aov", define="VF_AOV", group="aov", metavar="LIST",
                        help="output variables added to the EXR as channels of their own: depth (Z, FLOAT: "
                             "distance to the first entry into the mesh), steps (UINT: cell steps per pixel), "
                             "fragments (UINT: entries), hit (FLOAT: distance to the first opaque hit, an "
                             "opaque isosurface or a surface)")
    # files (the flag), or from Python also a (vertices, triangles) pair, a trimesh object or a list of them
    surface: object = _field(None, "--surface", define="VF_SURFACE", group="surface", action="append",
                             metavar="FILE", help="a surface trimesh reads (STL, OBJ, PLY, OFF, glTF); may be given "
                                                  "more than once")
    surface_color: tuple | None = _field(None, "--surface-color", group="surface", nargs=3, type=float,
                                         metavar=("R", "G", "B"), help="in [0, 1] (default: a light grey)")
    walls: bool = _field(False, "--walls", define="VF_SURFACE", group="surface", action="store_true",
                         help="the mesh's no-slip walls: boundary faces whose vertices all have zero velocity "
                              "(|velocity| <= 1e-6 of its maximum)")
    walls_where: str | None = _field(None, "--walls-where", define="VF_SURFACE", group="surface", metavar="EXPR",
                                     help="the boundary faces whose three vertices satisfy EXPR, ARRAY<=VALUE (also "
                                          ">=, <, >, ==)")
    # clip planes (vfray.look): each ray's interval cut exactly to what all of them keep
    clip: tuple = _field((), "--clip", define="VF_CLIP", group="clip", action="append", nargs=4, type=float,
                         metavar=("NX", "NY", "NZ", "D"), help="keep the points with NX x + NY y + NZ z <= D "
                                                               "(ParaView's default side); may be given more than once")
    clip_box: tuple | None = _field(None, "--clip-box", define="VF_CLIP", group="clip", nargs=6, type=float,
                                    metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"), help="keep the inside of the box")

    # the volume's shading (cl/vf_shade.h): vtkVolumeProperty's model and defaults, a headlight unless --light
    shade: bool = _field(False, "--shade", define="VF_SHADE", group="shade", action="store_true",
                         help="gradient-shade the volume (vtkVolumeProperty's model: ambient, diffuse, specular; "
                              "two-sided, white highlights): exact within each cell")
    ambient: float | None = _field(None, "--ambient", group="shade", type=float, metavar="KA",
                                   help=f"ambient coefficient (default {SHADE_DEFAULTS['ambient']:g})")
    diffuse: float | None = _field(None, "--diffuse", group="shade", type=float, metavar="KD",
                                   help=f"diffuse coefficient (default {SHADE_DEFAULTS['diffuse']:g})")
    specular: float | None = _field(None, "--specular", group="shade", type=float, metavar="KS",
                                    help=f"specular coefficient (default {SHADE_DEFAULTS['specular']:g})")
    specular_power: float | None = _field(None, "--specular-power", group="shade", type=float, metavar="P",
                                          help=f"specular power (default {SHADE_DEFAULTS['specular_power']:g})")
    light: tuple | None = _field(None, "--light", group="shade", nargs=3, type=float, metavar=("DX", "DY", "DZ"),
                                 help="a directional light travelling along (DX, DY, DZ) (default: a headlight "
                                      "along each ray)")

    # isosurfaces (cl/vf_iso.h): layers at the exact crossings of the field's values
    iso: tuple = _field((), "--iso", define="VF_ISO", group="iso", type="float_list", metavar="V[,V...]",
                        help="isosurfaces where the field crosses each value V, exactly (at most 8)")
    iso_color: tuple | None = _field(None, "--iso-color", group="iso", nargs=3, type=float, metavar=("R", "G", "B"),
                                     help="in [0, 1] (default: the transfer function's colour at each V)")
    iso_opacity: float | None = _field(None, "--iso-opacity", group="iso", type=float, metavar="O",
                                       help="in (0, 1] (default 1: opaque; the volume behind is then hidden)")

    # -- making one --------------------------------------------------------------------------------------
    @classmethod
    def of(cls, scheduler=None, **options) -> RenderOptions:
        """From keyword arguments (the command line's long options with `_` for `-`): SCHEDULER a name (None:
        the default) and its parameters among OPTIONS; an option nothing takes is a UsageError naming it."""
        from .schedulers import all_params

        if scheduler is not None and not isinstance(scheduler, str):
            raise UsageError(f"scheduler must be a name (`vfray render --scheduler help`), not "
                             f"{type(scheduler).__name__}")
        known, fields = set(all_params()), {f.name for f in dataclasses.fields(cls)} - {"scheduler", "params"}
        unknown = sorted(k for k in options if k not in known and k not in fields)
        if unknown:
            raise UsageError(f"unknown option{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}",
                             f"valid: {', '.join(sorted(known | fields))}")
        params = {k: v for k, v in options.items() if k in known and v is not None}
        given = {k: v for k, v in options.items() if k in fields and v is not None}
        return cls(scheduler=scheduler or cls.scheduler, params=tuple(sorted(params.items())), **given).checked()

    @classmethod
    def from_args(cls, args) -> RenderOptions:
        """From a parsed command line (the flags of `add_arguments` and the scheduler's)."""
        from .schedulers import all_params

        names = [f.name for f in dataclasses.fields(cls) if f.name != "params" and hasattr(args, f.name)]
        values = {n: getattr(args, n) for n in names}
        params = {k: getattr(args, k) for k in all_params() if getattr(args, k, None) is not None}
        return cls.of(values.pop("scheduler", None), **params, **values)

    def checked(self) -> RenderOptions:
        """The same options with their values normalised (sizes in bytes, AOV names in order, tuples), or a
        UsageError naming the bad one; the scheduler and its parameters are checked by making it."""
        from .blocks import parse_size

        fix = {"aov": aov_names(self.aov)}
        if self.precision is not None:
            fix["precision"] = precisions.get(self.precision).name
        if self.max_memory is not None:
            fix["max_memory"] = (parse_size(self.max_memory) if isinstance(self.max_memory, str)
                                 else int(self.max_memory))
        if self.max_steps is not None:
            if not isinstance(self.max_steps, numbers.Integral) or not int(self.max_steps) > 0:
                raise UsageError("max_steps must be a positive integer", repr(self.max_steps))
            fix["max_steps"] = int(self.max_steps)
        if self.surface_color is not None:
            color = tuple(float(c) for c in self.surface_color)
            if len(color) != 3:
                raise UsageError("surface_color must be three numbers (R, G, B)", repr(self.surface_color))
            fix["surface_color"] = color
        fix["walls"] = bool(self.walls)
        from .look import check_box, check_plane

        fix["clip"] = tuple(check_plane(p, f"clip plane {k + 1}") for k, p in enumerate(self.clip or ()))
        fix.update(self._checked_shade())
        fix.update(self._checked_iso())
        if self.clip_box is not None:
            fix["clip_box"] = check_box(self.clip_box)
        out = dataclasses.replace(self, **fix)
        out.make_scheduler()
        return out

    # -- using one ---------------------------------------------------------------------------------------
    def make_scheduler(self):
        """The scheduler object (a new one each call: one per device thread)."""
        from .schedulers import create

        return create(self.scheduler, **dict(self.params))

    def with_(self, **changes) -> RenderOptions:
        """These options with CHANGES (field names, or scheduler parameters), checked again."""
        from .schedulers import all_params

        params = dict(self.params)
        for k in [k for k in changes if k in all_params()]:
            params[k] = changes.pop(k)
        if "scheduler" in changes and changes["scheduler"] != self.scheduler:
            params = {}
        return dataclasses.replace(self, params=tuple(sorted((k, v) for k, v in params.items() if v is not None)),
                                   **changes).checked()

    def _checked_shade(self) -> dict:
        """The shading fields normalised, or a UsageError naming the bad one."""
        import math

        out = {"shade": bool(self.shade)}
        given = [k for k in (*SHADE_DEFAULTS, "light") if getattr(self, k) is not None]
        if given and not self.shade:
            raise UsageError(f"{', '.join(given)} shape the shading: add shade=True (--shade)")
        for k in SHADE_DEFAULTS:
            v = getattr(self, k)
            if v is not None:
                if not (isinstance(v, numbers.Real) and math.isfinite(v) and v >= 0):
                    raise UsageError(f"{k} must be a finite number >= 0", repr(v))
                out[k] = float(v)
        if self.light is not None:
            try:
                d = tuple(float(c) for c in self.light)
            except (TypeError, ValueError):
                d = ()
            if len(d) != 3 or not all(math.isfinite(c) for c in d) or not any(d):
                raise UsageError("light must be a direction of three finite numbers, not zero", repr(self.light))
            out["light"] = d
        return out

    def _checked_iso(self) -> dict:
        """The isosurface fields normalised, or a UsageError naming the bad one."""
        import math

        from .look import ISO_MAX

        try:
            values = tuple(float(v) for v in ((self.iso,) if isinstance(self.iso, numbers.Real) else self.iso or ()))
        except (TypeError, ValueError):
            raise UsageError("iso must be numbers (the isovalues)", repr(self.iso)) from None
        if not all(math.isfinite(v) for v in values) or len(values) > ISO_MAX:
            raise UsageError(f"iso must be at most {ISO_MAX} finite numbers", repr(self.iso))
        out = {"iso": values}
        if (self.iso_color is not None or self.iso_opacity is not None) and not values:
            raise UsageError("iso_color and iso_opacity shape isosurfaces: give iso=V (--iso V)")
        if self.iso_color is not None:
            c = tuple(float(v) for v in self.iso_color)
            if len(c) != 3 or not all(0.0 <= v <= 1.0 for v in c):
                raise UsageError("iso_color must be three numbers in [0, 1] (R, G, B)", repr(self.iso_color))
            out["iso_color"] = c
        if self.iso_opacity is not None:
            o = float(self.iso_opacity)
            if not 0.0 < o <= 1.0:
                raise UsageError("iso_opacity must lie in (0, 1]", repr(self.iso_opacity))
            out["iso_opacity"] = o
        return out

    def shade_params(self) -> dict | None:
        """The shading the kernels take (cl/vf_shade.h): the four coefficients (defaults vtkVolumeProperty's) and
        the light (None: the headlight); None without `shade`."""
        if not self.shade:
            return None
        return {**{k: SHADE_DEFAULTS[k] if getattr(self, k) is None else getattr(self, k) for k in SHADE_DEFAULTS},
                "light": self.light}

    def clip_planes(self):
        """The clip planes ((n, 4) world n.p <= D: vfray.look.planes_of), or None without any."""
        from .look import planes_of

        return planes_of(self.clip, self.clip_box)

    def defines(self) -> dict:
        """The kernel defines the options switch on (each field's `define` where the field is set)."""
        out = {}
        for f in dataclasses.fields(self):
            define = f.metadata.get("define")
            value = getattr(self, f.name)
            if define and value is not None and value is not False and not (isinstance(value, tuple) and not value):
                out[define] = True
        return out

    def argv(self) -> list[str]:
        """The flags of `vfray render` that make these options (surfaces as their files: an array or trimesh
        object has no flag, and is refused here)."""
        from .schedulers import all_params

        out = []
        for f in dataclasses.fields(self):
            value, meta = getattr(self, f.name), f.metadata
            if f.name == "params" or value is None or value is False or (isinstance(value, tuple) and not value):
                continue
            flag, kw = meta["flag"], meta["argparse"]
            if kw.get("action") == "store_true":
                out.append(flag)
            elif kw.get("action") == "append" and kw.get("nargs"):   # --clip: one flag per plane
                for item in value:
                    out += [flag, *(float_text(v) for v in item)]
            elif kw.get("action") == "append":
                for item in value if isinstance(value, list) else [value]:
                    if not isinstance(item, str) and not hasattr(item, "__fspath__"):
                        raise UsageError(f"{f.name} holds a {type(item).__name__}, which has no command line; "
                                         "give it as a file")
                    out += [flag, str(item)]
            elif f.name == "aov":
                out += [flag, ",".join(value)]
            elif f.name == "iso":
                out += [flag, ",".join(float_text(v) for v in value)]
            elif kw.get("nargs"):
                out += [flag, *(float_text(v) for v in value)]
            else:
                out += [flag, float_text(value) if isinstance(value, float) else str(value)]
        params = all_params()
        for name, value in self.params:
            p = params[name][0][1]
            out += [p.flag, float_text(value) if isinstance(value, float) else str(value)]
        return out


def float_text(x) -> str:
    """X as the shortest text that parses back to the same float (bitwise: json's repr)."""
    return json.dumps(float(x))
