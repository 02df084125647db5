"""The command line's grammar: every subcommand's parser and flags (vfray.cli runs them)."""

from __future__ import annotations

import argparse
import dataclasses

from .. import options, precision
from ..version import __version__
from . import args
from .args import Parser, positive_float, positive_int

VIEW_NAMES = ("auto", "+z", "-z", "+y", "-y", "+x", "-x", "iso")   # vfray.views.VIEWS and its default


def add_option_arguments(group, which: str) -> None:
    """The flags of the RenderOptions fields of WHICH group ("device", "surface", "clip", "shade", "iso",
    "scheduler", "output", "aov") on an argparse GROUP, from each field's metadata (vfray.options)."""
    for f in dataclasses.fields(options.RenderOptions):
        meta = f.metadata
        if meta.get("group") != which or not meta.get("flag"):
            continue
        kw = dict(meta["argparse"])
        if isinstance(kw.get("type"), str):
            kw["type"] = getattr(args, kw["type"])
        default = None if kw.get("action") == "append" else f.default
        group.add_argument(meta["flag"], dest=f.name, default=default, **kw)


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    """Input, camera, transfer function and device flags shared by render and compare."""
    g = p.add_argument_group("Input")
    g.add_argument("--q", metavar="Q.bin", help="PLOT3D solution file for a PLOT3D grid")
    g.add_argument("--mode", metavar="MODE.mod", help="SLAC mode file (NetCDF) for a SLAC mesh")
    g.add_argument("--scalar", metavar="NAME",
                   help="point or cell array to render (default: density, else the first point array that varies "
                        "over the cells, else a cell array); 'constant': uniform density, for a mesh without arrays; "
                        "a vector array is its magnitude (NAME or NAME_magnitude) or NAME:K for component K "
                        "(from 0, or x, y, z)")
    g.add_argument("--cell-to-point", action="store_true",
                   help="cell data averaged to the points (ParaView's Cell Data to Point Data) and rendered as point "
                        "data; by default cell data renders exactly, constant over each cell")
    g.add_argument("--time-step", type=int, metavar="K",
                   help="time step of an Exodus II file, OpenFOAM case or CGNS file to render (default: the last; "
                        "-1 is the last)")
    g.add_argument("--weld", type=float, metavar="TOL", help="merge vertices closer than TOL")
    g.add_argument("--nan-policy", choices=("error", "drop"), default="error",
                   help="NaN/inf in points or scalars: refuse (default) or drop the cells touching them")
    g.add_argument("--mesh-order", choices=("morton", "input"), default="morton",
                   help="the device's memory order of tets and points: along a Morton curve (default) or as the "
                        "file gives them (images may differ where ties are broken)")
    g = p.add_argument_group("Transfer function")
    g.add_argument("--tf", metavar="TF.json", help='{"color": [[s,r,g,b],...], "extinction": [[s,tau],...]} in a '
                   "file or inline (an argument starting with '{'), or a ParaView colormap preset (FILE.json#NAME "
                   "picks one; --range and --unit-distance apply)")
    g.add_argument("--cmap", metavar="NAME", help="a matplotlib colormap over the range (at most 32 knots), "
                   "instead of --tf (default with --range/--opacity/--unit-distance: viridis)")
    g.add_argument("--range", nargs=2, type=float, metavar=("LO", "HI"), help="the colormap's and opacity's range "
                   "(default: the scalar's)")
    g.add_argument("--opacity", metavar="MODE", help="ramp (0 to 0.5 over the range, default), flat (0.05) or "
                   "peaks:V1,V2,... (tents 5%% of the range wide at the values)")
    g.add_argument("--unit-distance", type=positive_float, metavar="D", help="the length over which an opacity o "
                   "absorbs the fraction o (ParaView's scalar opacity unit distance; default: the average cell size)")
    g = p.add_argument_group("Device")
    g.add_argument("--device", metavar="SPEC",
                   help="OpenCL device: P:D index or a name substring (see `vfray devices`); a comma-separated list "
                        "shares the frame's image blocks between devices (a SPEC named twice: another queue on it), "
                        "`all` every device")
    add_option_arguments(g, "device")   # --max-steps, --precision


def add_surface_arguments(p: argparse.ArgumentParser) -> None:
    """Opaque surfaces drawn in the volume (vfray.surfaces): render and orbit."""
    g = p.add_argument_group("Surfaces in the volume (opaque, headlight-shaded; each ray stops at the first)")
    add_option_arguments(g, "surface")   # --surface, --surface-color, --walls, --walls-where
    g = p.add_argument_group("Clip (each ray's interval cut exactly to what every plane keeps)")
    add_option_arguments(g, "clip")   # --clip, --clip-box
    g = p.add_argument_group("Shading (the volume's, exact within each cell)")
    add_option_arguments(g, "shade")   # --shade, --ambient, --diffuse, --specular, --specular-power, --light
    g = p.add_argument_group("Isosurfaces (exact crossings of the field, composited with the volume)")
    add_option_arguments(g, "iso")   # --iso, --iso-color, --iso-opacity


def add_scheduler_arguments(p: argparse.ArgumentParser) -> None:
    """`--scheduler` and one flag per scheduler parameter, generated from the registry's parameter tables."""
    from ..schedulers import all_params, names

    g = p.add_argument_group("Scheduler")
    add_option_arguments(g, "scheduler")   # --scheduler (its default: vfray.schedulers.DEFAULT)
    for name, owners in all_params().items():
        p0 = owners[0][1]
        helps = dict.fromkeys(q.help for _, q in owners)
        if len(helps) > 1:
            text = "; ".join(f"{n}: {q.help}" for n, q in owners)
        elif len(owners) < len(names()):
            text = f"{', '.join(n for n, _ in owners)}: {p0.help}"
        else:
            text = p0.help
        g.add_argument(p0.flag, dest=name, type=p0.type, choices=p0.choices or None, metavar=p0.metavar,
                       help=text.replace("%", "%%"))


def add_orbit_parser(sub) -> None:
    """`vfray orbit`: render's scene, view and scheduler flags, and the turntable's own."""
    from ..movie import DEFAULT_FPS

    o = sub.add_parser("orbit", help="a turntable around a mesh: N frames (EXR + PNG), optionally a GIF or MP4")
    o.add_argument("mesh", metavar="MESH", nargs="?", help="tetrahedral mesh (any format `vfray render` reads)")
    add_scene_arguments(o)
    g = o.add_argument_group("Camera")
    g.add_argument("--frames", type=positive_int, metavar="N",
                   help="frames around the full circle; frame k is turned 360 k / N degrees")
    g.add_argument("--width", type=positive_int, default=512, metavar="W")
    g.add_argument("--height", type=positive_int, default=512, metavar="H")
    g.add_argument("--view", metavar="NAME", choices=VIEW_NAMES, help="the base view, as in `vfray render` "
                   "(default: auto); the orbit turns about its up vector")
    g.add_argument("--fov", type=float, metavar="DEGREES", help="perspective, vertical field of view (default: "
                   "orthographic)")
    g.add_argument("--elevation", type=float, default=0.0, metavar="DEG", help="raise the eye DEG toward the up "
                   "vector (clamped to +-89 degrees) for every frame")
    g.add_argument("--azimuth", type=float, default=0.0, metavar="START", help="the first frame's turn, degrees")
    g.add_argument("--zoom", type=positive_float, metavar="F", help="magnify F times")
    o.add_argument("--mpi-timeout", type=positive_float, default=60.0, metavar="SECONDS",
                   help="under mpiexec: a rank silent this long on a frame ends the job (default 60)")
    add_surface_arguments(o)
    add_scheduler_arguments(o)
    g = o.add_argument_group("Output")
    g.add_argument("-o", "--output", metavar="DIR", help="folder of frame_0000.exr, "
                   "frame_0000.png, ... and orbit.json (made if missing); a folder holding the same orbit resumes it")
    movie = g.add_mutually_exclusive_group()
    movie.add_argument("--gif", metavar="ORBIT.gif", help="the frames as a GIF looping forever (vfray[movie])")
    movie.add_argument("--mp4", metavar="ORBIT.mp4", help="the frames as an H.264 MP4 (vfray[movie]; an odd size "
                       "gets a black column or row)")
    g.add_argument("--fps", type=positive_float, default=DEFAULT_FPS, metavar="F", help="the movie's frames per "
                   f"second (default {DEFAULT_FPS:g})")
    g.add_argument("--restart", action="store_true", help="render every frame anew, replacing the orbit in DIR")
    add_option_arguments(g, "output")   # --max-memory
    g.add_argument("--quiet", action="store_true", help="no progress or summary on stderr")


def add_view_parser(sub) -> None:
    """`vfray view`: render's scene, transfer-function, device and scheduler flags, and the server's own."""
    v = sub.add_parser("view", help="explore a mesh in the browser, rendered exactly by vfray (vfray[view])")
    v.add_argument("mesh", metavar="MESH", help="tetrahedral mesh (any format `vfray render` reads)")
    add_scene_arguments(v)
    g = v.add_argument_group("Camera")
    g.add_argument("--width", type=positive_int, default=512, metavar="W", help="the frame's width (default 512)")
    g.add_argument("--height", type=positive_int, default=512, metavar="H", help="the frame's height (default 512)")
    g.add_argument("--view", metavar="NAME", choices=VIEW_NAMES, help="the first view (default: auto)")
    g.add_argument("--fov", type=float, metavar="DEGREES", help="perspective (default: orthographic)")
    add_surface_arguments(v)
    add_scheduler_arguments(v)
    v.set_defaults(scheduler="ray", mpi_timeout=None)   # ray: the fastest on a CPU, for interactive frames
    g = v.add_argument_group("Server")
    g.add_argument("--port", type=int, default=0, metavar="N", help="the port (default: a free one)")
    g.add_argument("--host", default="127.0.0.1", metavar="ADDR", help="the address to serve on (default "
                   "127.0.0.1: this machine only; another prints a warning)")
    g.add_argument("--no-browser", action="store_true", help="print the URL, do not open a browser")


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="vfray", description="Exact, watertight VF-Ray volume rendering of tetrahedral meshes (OpenCL).")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.add_argument("--version", action="version", version=f"vfray {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)

    r = sub.add_parser("render", help="render a mesh to OpenEXR")
    r.add_argument("mesh", metavar="MESH", nargs="?",
                   help="tetrahedral mesh (.vtu/.vtk/.msh/... via meshio, PLOT3D, .vts, SLAC .ncdf)")
    add_scene_arguments(r)
    g = r.add_argument_group("Camera")
    g.add_argument("--width", type=positive_int, default=512, metavar="W")
    g.add_argument("--height", type=positive_int, default=512, metavar="H")
    g.add_argument("--view", metavar="NAME", choices=VIEW_NAMES,
                   help=f"{', '.join(VIEW_NAMES)}: +z looks toward -z with +y up, +y and +x have +z up, iso looks "
                        "from the (+1, +1, +1) diagonal; auto (default): the view whose orthographic silhouette of the "
                        "mesh is largest. Each frames the whole mesh")
    g.add_argument("--eye", nargs=3, type=float, metavar=("X", "Y", "Z"), help="the eye (instead of a view's)")
    g.add_argument("--center", nargs=3, type=float, metavar=("X", "Y", "Z"))
    g.add_argument("--up", nargs=3, type=float, metavar=("X", "Y", "Z"))
    proj = g.add_mutually_exclusive_group()
    proj.add_argument("--ortho", type=positive_float, metavar="HALF_HEIGHT",
                      help="orthographic, image spans +-HALF_HEIGHT vertically")
    proj.add_argument("--fov", type=float, metavar="DEGREES", help="perspective, vertical field of view")
    g.add_argument("--azimuth", type=float, metavar="DEG", help="turn the eye DEG about the view's up vector "
                   "(the verbs apply in this order, after the view)")
    g.add_argument("--elevation", type=float, metavar="DEG", help="raise the eye DEG toward the up vector (the "
                   "result clamped to +-89 degrees)")
    g.add_argument("--zoom", type=positive_float, metavar="F", help="magnify F times")
    add_surface_arguments(r)
    add_scheduler_arguments(r)
    g = r.add_argument_group("Output")
    g.add_argument("-o", "--output", metavar="OUT.exr", help="OpenEXR output (default: MESH name .exr)")
    g.add_argument("--png", metavar="PREVIEW.png", help="sRGB preview over black")
    add_option_arguments(g, "aov")   # --aov
    g.add_argument("--stats", metavar="STATS.json", help="timings and counts as JSON")
    add_option_arguments(g, "output")   # --max-memory
    g.add_argument("--repeat", type=positive_int, default=0, metavar="N",
                   help="render N >= 1 times after a warm-up; report medians")
    g.add_argument("--quiet", action="store_true", help="no progress or summary on stderr")
    g = r.add_argument_group("Under mpiexec (vfray[mpi]): the frame's image blocks shared by the ranks")
    g.add_argument("--distribute", choices=("image", "data"), default="image",
                   help="image (default): every rank holds the mesh and takes image blocks; data: rank 0 cuts the "
                        "mesh into one part per rank (for meshes no single device holds), fragments composited "
                        "by the ranks owning the blocks")
    g.add_argument("--mpi-timeout", type=positive_float, default=60.0, metavar="SECONDS",
                   help="a rank silent this long in a frame ends the job (default 60)")

    add_orbit_parser(sub)
    add_view_parser(sub)

    d = sub.add_parser("devices", help="list OpenCL devices, the SPEC to pass to --device, and whether each builds")
    d.add_argument("--probe", metavar="SPEC",
                   help="only probe SPEC (a SPEC, or `pocl`): exit 0 if it builds vfray's kernels, else print why "
                        "in one line and exit 3")

    i = sub.add_parser("info", help="what a mesh is and what vfray would make of it (no rendering)")
    i.add_argument("mesh", metavar="MESH", help="a mesh file (any format `vfray render` reads)")
    i.add_argument("--q", metavar="Q.bin", help="PLOT3D solution file for a PLOT3D grid")
    i.add_argument("--mode", metavar="MODE.mod", help="SLAC mode file (NetCDF) for a SLAC mesh")
    i.add_argument("--scalar", metavar="NAME", help="the array `vfray render` would render (NAME, NAME:K)")
    i.add_argument("--time-step", type=int, metavar="K", help="Exodus/OpenFOAM/CGNS time step (default: last)")
    i.add_argument("--weld", type=float, metavar="TOL", help="merge vertices closer than TOL")
    i.add_argument("--nan-policy", choices=("error", "drop"), default="error")
    i.add_argument("--precision", choices=precision.CHOICES, default="single",
                   help="the precision whose preparation and device memory to report")
    i.add_argument("--json", action="store_true", help="the same as JSON on stdout")

    s = sub.add_parser("surface", help="the mesh's boundary, or its no-slip walls, as a triangle surface (trimesh)")
    s.add_argument("mesh", metavar="MESH", help="a mesh file (any format `vfray render` reads)")
    s.add_argument("--q", metavar="Q.bin", help="PLOT3D solution file for a PLOT3D grid")
    s.add_argument("--mode", metavar="MODE.mod", help="SLAC mode file (NetCDF) for a SLAC mesh")
    s.add_argument("--scalar", metavar="NAME", help="the array `vfray render` would render: with --nan-policy drop, "
                   "the cells dropped are the render's (default: none, the shape alone)")
    s.add_argument("--time-step", type=int, metavar="K", help="Exodus/OpenFOAM/CGNS time step (default: last)")
    s.add_argument("--weld", type=float, metavar="TOL", help="merge vertices closer than TOL")
    s.add_argument("--nan-policy", choices=("error", "drop"), default="error")
    s.add_argument("--precision", choices=precision.CHOICES, default="single",
                   help="the precision whose preparation (tet orientation) the triangles' winding follows")
    s.add_argument("-o", "--output", metavar="OUT", required=True,
                   help="the surface file: .ply, .stl, .obj, .off or .glb (by suffix)")
    w = s.add_mutually_exclusive_group()
    w.add_argument("--walls", action="store_true",
                   help="only the no-slip walls: boundary faces whose three vertices have |velocity| <= 1e-6 of its "
                        "largest (the point array velocity, else velocity_magnitude)")
    w.add_argument("--walls-where", metavar="EXPR",
                   help="only the boundary faces whose three vertices satisfy ARRAY<=VALUE (or >=, <, >, ==; ARRAY "
                        "a point array, NAME:K a vector's component)")

    c = sub.add_parser("compare", help="scheduler comparison study (the paper's tables)")
    c.add_argument("rest", nargs=argparse.REMAINDER)
    return p


def _joined_views(argv: list) -> list:
    """`--view -x` as `--view=-x`: argparse would take the negative views' names for options."""
    out = []
    for a in argv:
        if out and out[-1] == "--view" and a in ("-x", "-y", "-z"):
            out[-1] = f"--view={a}"
        else:
            out.append(a)
    return out
