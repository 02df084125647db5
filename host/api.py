"""The Python API: `vfray.load`, `vfray.Mesh`, `vfray.render`, `vfray.render_to_file`, `vfray.Renderer`,
`vfray.Image`. The command line is a layer over it (`vfray render` is `render_to_file`): one set of defaults,
one code path.

    mesh = vfray.load("wing.vtu", scalar="pressure")
    img = vfray.render(mesh)                      # the default camera and transfer function, scheduler tile
    img.save("wing.exr"); img.rgba                # (H, W, 4) premultiplied RGBA
    r = vfray.Renderer(mesh)                      # the mesh stays on the device for many frames
    stats = r.render_to_file("big.exr", vfray.Camera(...), preview="big.png", max_memory="1.5G")

Options are one record, vfray.RenderOptions (vfray.options), given whole (`options=`) or as keyword arguments:
the command line's long options with `_` for `-`: the scheduler's parameters (`face_cache`, `cache_size`,
`tiles`, …), `precision`, `max_memory`, `max_steps`, `aov`, `surface`, `walls`…; an unknown one is a UsageError
naming it."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import statistics
import time
import warnings

import numpy as np

from . import exr, look, output
from . import precision as precisions
from . import tf as tfmod
from .camera import Camera
from .errors import UsageError
from .frame import WholeFrame
from .image import AOVS, FLOAT_AOVS, Image, exr_extras
from .mesh import TetMesh, prepare
from .options import RenderOptions
from .parallel import FrameArgs
from .parallel.runner import Behind, FrameCancelled
from .readers import CONSTANT, choose_scalar
from .readers import MeshData as RawMesh
from .readers import load as read_mesh
from .readers.base import cell_to_point as cell_to_point_values
from .readers.base import choose_cell_scalar
from .version import __version__

DEFAULT_SIZE = 512          # the default camera's width and height (the command line's --width/--height)
class Mesh:
    """A tetrahedral mesh with one scalar field, as the user gave it: `points` (n, 3) float64, `tets` (m, 4)
    int64 (other cell types already split into tets by the reader), and `scalar` (n,) float64 at the points or
    `cell_scalar` (m,) float64 per tet (cell data: rendered piecewise constant, exactly; CELL_TO_POINT averages
    it to the points first), named `scalar_name`. Rendering prepares it (validation, orientation, adjacency:
    vfray.mesh.prepare) once per precision."""

    def __init__(self, raw: RawMesh, scalar: str | None = None, *, weld: float | None = None,
                 nan_policy: str = "error", cell_to_point: bool = False, order: str = "morton"):
        self.raw = raw
        cell = choose_cell_scalar(raw, scalar)
        if cell is not None:
            self.scalar_name, self.cell_scalar = cell, np.asarray(raw.cell_data[cell], np.float64)
            self.scalar = cell_to_point_values(raw, cell) if cell_to_point else None
        else:
            self.scalar_name, values = choose_scalar(raw, scalar, raw.tets)
            self.scalar, self.cell_scalar = np.asarray(values, np.float64), None
        self._choice, self._weld, self._nan_policy, self._cell_to_point = scalar, weld, nan_policy, cell_to_point
        self._order = order   # the device's memory order (vfray.mesh.prepare's order=)
        self._prepared: dict = {}

    @classmethod
    def from_arrays(cls, points, tets, scalar=None, *, cell_scalar=None, name: str = "scalar",
                    weld: float | None = None, nan_policy: str = "error", cell_to_point: bool = False,
                    source: str = "<arrays>", order: str = "morton") -> Mesh:
        """POINTS (n, 3), TETS (m, 4) vertex indices, and SCALAR (n,) at the points or CELL_SCALAR (m,) per tet
        (neither: uniform density); float64 points and int64 tets are held as given, not copied. ORDER: as
        vfray.load's."""
        pts = np.asarray(points, np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise UsageError(f"points must have shape (n, 3), not {pts.shape}", source)
        cells = np.asarray(tets)
        if cells.ndim != 2 or cells.shape[1] != 4 or cells.dtype.kind not in "iu":
            raise UsageError(f"tets must be integer vertex indices of shape (m, 4), not {cells.dtype} {cells.shape}",
                             source)
        data, cell_data = {}, {}
        if scalar is not None and cell_scalar is not None:
            raise UsageError("give scalar (at the points) or cell_scalar (per tet), not both", source)
        if scalar is not None:
            values = np.asarray(scalar, np.float64)
            if values.shape != (len(pts),):
                raise UsageError(f"scalar must have shape ({len(pts)},) (one value per point), not {values.shape}",
                                 source)
            data[name] = values
        if cell_scalar is not None:
            values = np.asarray(cell_scalar, np.float64)
            if values.shape != (len(cells),):
                raise UsageError(f"cell_scalar must have shape ({len(cells)},) (one value per tet), not "
                                 f"{values.shape}", source)
            cell_data[name] = values
        # the caller's arrays as they are where their dtype is already the raw mesh's (no copy to hold)
        raw = RawMesh(pts, cells.astype(np.int64, copy=False), data, source, {"format": "arrays"}, cell_data)
        return cls(raw, name if data or cell_data else CONSTANT, weld=weld, nan_policy=nan_policy,
                   cell_to_point=cell_to_point, order=order)

    def with_scalar(self, scalar: str) -> Mesh:
        """The same mesh, read the same way, rendering array SCALAR (a name as `--scalar` takes)."""
        return Mesh(self.raw, scalar, weld=self._weld, nan_policy=self._nan_policy, cell_to_point=self._cell_to_point,
                    order=self._order)

    @property
    def points(self) -> np.ndarray:
        return self.raw.points

    @property
    def tets(self) -> np.ndarray:
        return self.raw.tets

    @property
    def source(self) -> str:
        return self.raw.source

    def prepared(self, precision=None, *, warn: bool = True) -> TetMesh:
        """The device-ready TetMesh in PRECISION (single by default), made once; its warnings (cells the
        precision cannot hold) are issued as Python warnings when it is made, unless not WARN."""
        prec = precisions.get(precision)
        if prec.name not in self._prepared:
            tm = prepare(self.raw, self._choice, weld=self._weld, nan_policy=self._nan_policy, precision=prec,
                         cell_to_point=self._cell_to_point, order=self._order)
            self._prepared[prec.name] = tm
            if warn:
                for line in [*self.raw.info.get("warnings", []), *tm.warnings]:
                    warnings.warn(f"{self.source}: {line}", UserWarning, stacklevel=3)
        return self._prepared[prec.name]

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64 min and max corner of the points the cells use."""
        return self.prepared(next(iter(self._prepared), None)).bounds

    def __repr__(self) -> str:
        return (f"vfray.Mesh({self.source!r}: {len(self.points):,} points, {len(self.tets):,} tets, "
                f"scalar {self.scalar_name!r})")


def load(source, scalar: str | None = None, *, q=None, mode=None, time_step: int | None = None,
         weld: float | None = None, nan_policy: str = "error", cell_to_point: bool = False,
         order: str = "morton") -> Mesh:
    """A Mesh from a file (any format `vfray render` reads; Q a PLOT3D solution, MODE a SLAC mode file,
    TIME_STEP an Exodus II, OpenFOAM or CGNS step) or from a meshio.Mesh; SCALAR names the point or cell array to
    render (CELL_TO_POINT: a cell array averaged to the points); ORDER is the device's memory order, "morton"
    (the default: tets and points along a space-filling curve) or "input" (vfray.mesh.prepare)."""
    if hasattr(source, "cells") and hasattr(source, "points") and not isinstance(source, (str, os.PathLike)):
        from .readers.meshio_reader import convert

        raw = convert(source)
    else:
        raw = read_mesh(source, q=q, mode=mode, time_step=time_step)
    return Mesh(raw, scalar, weld=weld, nan_policy=nan_policy, cell_to_point=cell_to_point, order=order)


def _as_mesh(mesh) -> Mesh | TetMesh:
    if isinstance(mesh, (Mesh, TetMesh)):
        return mesh
    raise UsageError(f"expected a vfray.Mesh (vfray.load, vfray.Mesh.from_arrays), not {type(mesh).__name__}")


def as_tf(tf, mesh: TetMesh) -> tfmod.TransferFunction:
    """TF as a TransferFunction: one already, its dict, a JSON file's path (vfray's or a ParaView preset), or
    None (the default)."""
    if tf is None:
        return tfmod.default_for(mesh)
    if isinstance(tf, tfmod.TransferFunction):
        return tf
    if isinstance(tf, dict):
        return tfmod.from_dict(tf)
    if isinstance(tf, (str, os.PathLike)):
        return tfmod.load(tf, mesh)   # MESH: a ParaView preset's unit distance and scalar range
    raise UsageError(f"tf must be a vfray.TransferFunction, its dict or a JSON file, not {type(tf).__name__}")


def render_options(scheduler=None, options=None, **kw) -> RenderOptions:
    """The frame's RenderOptions: OPTIONS (a RenderOptions) changed by keyword arguments KW, or made from KW;
    SCHEDULER a name, or a scheduler object (its name and parameters; parameters then go with a name)."""
    if scheduler is not None and not isinstance(scheduler, str):
        from .schedulers import all_params

        given = sorted(k for k, v in kw.items() if k in all_params() and v is not None)
        if given:
            raise UsageError(f"scheduler parameters ({', '.join(given)}) go with a scheduler name, not an object")
        kw = {**dict(scheduler.params), **kw}
        scheduler = scheduler.name
    if options is None:
        return RenderOptions.of(scheduler, **kw)
    if not isinstance(options, RenderOptions):
        raise UsageError(f"options must be a vfray.RenderOptions, not {type(options).__name__}")
    changes = {k: v for k, v in kw.items() if v is not None and v != ()}
    return options.with_(**({"scheduler": scheduler} if scheduler else {}), **changes) if changes or scheduler \
        else options


def _discard(row0, rows, extra=None) -> None:
    """The band sink of runs whose image is not kept (repeat)."""


class _TimedSink:
    """A band sink that passes bands to WRITE and counts the seconds spent there."""

    def __init__(self, write):
        self.write, self.seconds = write, 0.0

    def __call__(self, row0, rows, extra=None) -> None:
        t0 = time.perf_counter()
        self.write(row0, rows, extra)
        self.seconds += time.perf_counter() - t0


def median_stats(runs: list[dict]) -> dict:
    """The last run's stats with every timing replaced by its median over RUNS."""
    out = dict(runs[-1])
    out["timings_s"] = {k: statistics.median(r["timings_s"][k] for r in runs) for k in runs[-1]["timings_s"]}
    tr = out["timings_s"]["traverse"]
    out["steps_per_s"] = out["cell_steps"] / tr if tr > 0 else 0.0
    out["rays_per_s"] = out["rays"] / tr if tr > 0 else 0.0
    out["repeat"] = len(runs)
    out["timings_all_s"] = {k: [r["timings_s"][k] for r in runs] for k in runs[-1]["timings_s"]}
    return out


class Renderer:
    """MESH (a vfray.Mesh, or a prepared TetMesh) kept on DEVICE (a SPEC string such as `vfray devices`
    prints, an open vfray.device.Device, a list of them, or None: the default) in PRECISION, for many frames
    with no re-upload. MAX_STEPS bounds a ray's cell steps (default: the number of tets).

    Under `mpiexec` (COMM None: MPI's world when a launcher started this process; False: this process alone)
    every call is collective and shares the frame over the ranks (README "Several devices and MPI ranks"):
    rank 0 gets the Image (and writes the files), the other ranks None. DISTRIBUTE "image": every rank holds
    the mesh; "data": rank 0 alone holds it (`Renderer(mesh, distribute="data")` there,
    `Renderer(None, distribute="data")` elsewhere) and sends each rank its part."""

    def __init__(self, mesh, device=None, *, precision=None, max_steps: int | None = None, comm=None,
                 distribute: str = "image", mpi_timeout: float | None = None):
        from . import parallel
        from .device import Device, open_devices
        from .parallel.distribute import pipelines_for

        if distribute not in parallel.DISTRIBUTE:
            raise UsageError(f"distribute must be one of {', '.join(parallel.DISTRIBUTE)}", repr(distribute))
        if comm is None:
            from .parallel.mpi import world

            comm = world()
        comm = comm or None
        data = distribute == "data" and comm is not None and comm.size > 1
        devices = ([device] if isinstance(device, Device) else list(device) if isinstance(device, (list, tuple))
                   else open_devices(device))
        self.device = devices[0]
        self.mesh, self.tet_mesh = None, None
        if mesh is None and not (data and comm.rank > 0):
            raise UsageError("Renderer(None) is for the ranks > 0 of MPI data mode (distribute='data')")
        if mesh is not None:
            mesh = _as_mesh(mesh)
            if isinstance(mesh, TetMesh):
                if precision is not None and precisions.get(precision) != mesh.precision:
                    raise UsageError(f"the mesh was prepared in {mesh.precision.name} precision, not {precision}")
                self.tet_mesh = mesh
            else:
                prec = precisions.get(precision)
                for d in devices:
                    prec.check(d)   # before preparing: a device without float64 fails at once
                self.mesh, self.tet_mesh = mesh, mesh.prepared(prec)
        if max_steps is not None and not int(max_steps) > 0:
            raise UsageError("max_steps must be positive", str(max_steps))
        self.max_steps = None if max_steps is None else int(max_steps)
        held = self.tet_mesh
        if data:   # rank 0 keeps the whole mesh for the camera, TF and walls; each rank's devices get its part
            from .parallel.mpi_data import scatter

            held = scatter(comm, self.tet_mesh)
            self.tet_mesh = self.tet_mesh if comm.rank == 0 else held
        self.pipelines = pipelines_for(held, devices, max_steps)
        self.pipeline = self.pipelines[0]
        self.runner = parallel.runner_for(self.pipelines, comm, distribute, mpi_timeout)

    @property
    def precision(self):
        return self.pipeline.precision

    @contextlib.contextmanager
    def alone(self):
        """Within: this process's devices render whole frames alone (an MPI orbit's frames, one rank each)."""
        runner, self.runner = self.runner, self.runner.local()
        try:
            yield self
        finally:
            self.runner = runner

    def set_scalar(self, scalar: str) -> TetMesh:
        """Render the mesh's array SCALAR from now on (a point array in place of a point array, cell data in
        place of cell data): its values are written over the device's, the topology is not uploaded again.
        Returns the mesh prepared with it."""
        if self.mesh is None:
            raise UsageError("set_scalar needs the vfray.Mesh the Renderer holds, not a prepared TetMesh")
        return self.set_values(self.mesh.with_scalar(scalar))

    def set_values(self, mesh: Mesh) -> TetMesh:
        """Render MESH from now on: the same points and cells as the Renderer's with other values (another
        array, another time step of the file), written over the device's in place (DeviceMesh.with_scalar
        refuses another mesh). Returns MESH prepared."""
        if not isinstance(mesh, Mesh):
            raise UsageError(f"set_values takes a vfray.Mesh, not {type(mesh).__name__}")
        tet = mesh.prepared(self.precision)
        for p in self.pipelines:
            p.set_scalar(tet)
        self.mesh, self.tet_mesh = mesh, tet
        return tet

    def default_camera(self, width: int = DEFAULT_SIZE, height: int = DEFAULT_SIZE) -> Camera:
        """The command line's default: the 'auto' view (the largest silhouette), framing the whole mesh."""
        return Camera.view(self.tet_mesh, "auto", width, height)

    def _frame(self, camera, tf, opts: RenderOptions) -> FrameArgs:
        if opts.precision is not None and precisions.get(opts.precision) != self.precision:
            raise UsageError(f"this Renderer holds the mesh in {self.precision.name} precision; make another "
                             f"for {opts.precision}")
        if opts.max_steps is not None and opts.max_steps != self.max_steps:
            raise UsageError("max_steps is the Renderer's (vfray.Renderer(mesh, max_steps=N))")
        camera = self.default_camera() if camera is None else camera
        if not isinstance(camera, Camera):
            raise UsageError(f"camera must be a vfray.Camera, not {type(camera).__name__}")
        surface = self._surface(opts)
        planes = opts.clip_planes()
        if (opts.shade or opts.iso) and self.tet_mesh.cell_scalar is not None:
            raise UsageError(f"{'shade' if opts.shade else 'iso'} needs point data: a cell array is constant over "
                             "each cell, with no gradient or crossing inside", "--cell-to-point makes it point data")
        tf = as_tf(tf, self.tet_mesh)
        lo, hi = self.tet_mesh.scalar_range
        iso = look.iso_table(opts.iso, tf, opts.iso_color, opts.iso_opacity, max(abs(lo), abs(hi), hi - lo))
        for p in self.pipelines:
            p.set_surface(surface)   # before the programs are built: VF_SURFACE
            p.set_look(planes, opts.shade_params(), iso)   # ... and VF_CLIP, VF_SHADE, VF_ISO
        return FrameArgs(camera.whole(), tf, opts.make_scheduler(), opts.max_memory, bool(opts.aov), surface=surface,
                         clip=planes, shade=opts.shade_params(), iso=iso)

    def _surface(self, opts: RenderOptions):
        """The opaque surface of a frame (surfaces.Surface or None): SURFACE (files, arrays, trimesh objects)
        and, with WALLS or WALLS_WHERE, the mesh's walls (vfray.walls), in SURFACE_COLOR; kept while the
        same options come back, so that a Renderer's frames upload it once."""
        key = (repr(opts.surface), opts.surface_color, opts.walls, opts.walls_where)
        if getattr(self, "_surface_key", None) != key:
            self._surface_key, self._surface_value = key, surface_from(self.mesh, self.precision, opts)
        return self._surface_value

    def attributes(self, sched) -> dict:
        """The EXR header's attributes: the software and its version, the device, scheduler, mesh, scalar,
        precision."""
        return {"software": f"vfray {__version__}", "vfray_version": __version__,
                "vfray_scheduler": sched.label(), "vfray_device": self.device.name,
                "vfray_mesh": str(self.tet_mesh.source), "vfray_scalar": self.tet_mesh.scalar_name,
                "vfray_precision": self.precision.name}

    def frame_stats(self, stats: dict, camera: Camera, sched) -> dict:
        """A frame's statistics as `--stats` writes them: the device, precision, scheduler, mesh and camera
        around the pipeline's own figures."""
        mesh = self.tet_mesh
        return {"vfray_version": __version__, "device": self.device.name, "device_info": self.device.info(),
                "precision": self.precision.name, "scheduler": sched.label(), "scheduler_params": sched.params,
                "mesh_file": str(mesh.source), "scalar": mesh.scalar_name, "camera": camera.describe(), **stats,
                # these counts always (0 when absent), first; then whatever else the preprocessing counted
                "mesh": {**dict.fromkeys(("points", "tets", "boundary_faces", "inverted_fixed", "degenerate"), 0),
                         **mesh.counts},
                "device_mesh_bytes": self.pipeline.device_mesh_bytes,
                "device_mesh_bytes_per_tet": self.pipeline.device_mesh_bytes / max(len(mesh.tets), 1)}

    def render(self, camera: Camera | None = None, tf=None, *, scheduler=None, aov=(), options=None, cancel=None,
               **kw) -> Image | None:
        """One frame (the whole image in memory; `render_to_file` streams frames of any size); AOV names the
        output variables to add (AOVS: depth, steps, fragments); OPTIONS a vfray.RenderOptions, changed by the
        keyword arguments (or made from them). CANCEL, a callable, is asked after every band: True stops the
        frame there with FrameCancelled (the viewer's full frame when the user moves again). None on an MPI
        rank other than 0."""
        if not self.runner.root:
            return self._follow(1)
        opts = render_options(scheduler, options, aov=aov, **kw)
        names = opts.aov
        args = self._frame(camera, tf, opts)
        build_s = self._build(args.scheduler, bool(names))
        whole = WholeFrame(args.camera, self.precision.dtype, bool(names))
        args.sink_bytes = whole.nbytes

        def keep(row0, rows, extra=None):
            whole.keep(row0, rows, extra)
            if cancel is not None and row0 + len(rows) < args.camera.height and cancel():
                raise FrameCancelled(f"frame cancelled after row {row0 + len(rows)} of {args.camera.height}")

        with self._collective():
            stats = self.runner.frame(args, keep)
        stats["timings_s"]["build"] = build_s
        extra = {a: whole.aovs[a] for a in names}
        attrs = {**self.attributes(args.scheduler), **({"vfray_aov": ",".join(names)} if names else {})}
        return Image(whole.image, self.frame_stats(stats, args.camera, args.scheduler), attrs, **extra)

    def _build(self, sched, aov: bool) -> float:
        """Every device's programs for SCHED (with or without the AOVs' kernels); the seconds spent building."""
        seconds = 0.0
        for p in self.pipelines:
            p.aov = aov
            seconds += p.warm_build(sched)
        return seconds

    def _follow(self, frames: int) -> None:
        """An MPI rank other than 0: its share of the FRAMES frames rank 0 renders."""
        with self._collective():
            for _ in range(frames):
                self.runner.run(None, _discard)
        return None

    @contextlib.contextmanager
    def _collective(self):
        """An exception inside ends an MPI job with one line from rank 0 (the runner's `failed`); outside MPI it
        is raised as it is."""
        try:
            yield
        except BaseException as exc:
            self.runner.failed(exc)
            raise

    def render_to_file(self, path, camera: Camera | None = None, tf=None, *, preview=None, repeat: int = 0,
                       attributes: dict | None = None, scheduler=None, aov=(), options=None, **kw) -> dict | None:
        """Render to the OpenEXR file PATH (and an sRGB PNG PREVIEW), band by band as the frame is traced: the
        whole frame is never held, and nothing is left half-written. REPEAT renders the frame that many times
        first (a warm-up, then timed runs: the stats' timings are medians); AOV adds the EXR channels of
        AOVS; OPTIONS as for `render`. Returns the stats (None on an MPI rank other than 0, which writes
        nothing)."""
        if not int(repeat) >= 0:
            raise UsageError("repeat must be >= 0", str(repeat))
        if not self.runner.root:
            return self._follow(int(repeat) + 1)
        opts = render_options(scheduler, options, aov=aov, **kw)
        names = opts.aov
        args = self._frame(camera, tf, opts)
        camera, sched = args.camera, args.scheduler
        for p in (path, preview):
            if p:
                output.check_writable(p)
        build_s = self._build(sched, bool(names))
        attrs = {**self.attributes(sched), **(attributes or {})}
        if names:
            attrs["vfray_aov"] = ",".join(names)
        extra = [(AOVS[a], exr.FLOAT if a in FLOAT_AOVS else exr.UINT) for a in names]

        def write(row0, rows, aovs=None):
            streams.write(row0, rows, exr_extras(aovs, names) if names else None)

        with self._collective():
            # a warm-up and the timed runs but the last, their images not kept
            runs = [self.runner.frame(dataclasses.replace(args, aov=False), _discard) for _ in range(int(repeat))]
            planned = self.runner.plan(args)   # a budget too small for any band is refused before an output exists
            with output.ImageStreams(path, camera.width, camera.height, attrs, png=preview, extra=extra) as streams:
                sink = _TimedSink(write)
                with Behind(sink) as behind:   # each band written while the next one renders
                    last = self.runner.run(planned, behind)
                    waited = behind.waited
        last["timings_s"]["total"] -= waited   # the writing the frame waited for: the writers' time is `write`
        if runs:
            runs = runs[1:] + [last]
        stats = median_stats(runs) if runs else last
        stats["timings_s"].update(build=build_s, write=sink.seconds)
        return self.frame_stats(stats, camera, sched)


def render(mesh, camera: Camera | None = None, tf=None, *, device=None, scheduler=None, aov=(), options=None,
           **kw) -> Image:
    """One frame of MESH (vfray.load, vfray.Mesh.from_arrays) with CAMERA (default: the whole mesh,
    512 x 512) and TF (a TransferFunction, its dict or JSON file; default: the command line's), on DEVICE."""
    opts = render_options(scheduler, options, aov=aov, **kw)
    r = Renderer(mesh, device, precision=opts.precision, max_steps=opts.max_steps)
    return r.render(camera, tf, options=opts)


def render_to_file(path, mesh, camera: Camera | None = None, tf=None, *, device=None, scheduler=None,
                   preview=None, repeat: int = 0, aov=(), options=None, **kw) -> dict:
    """`vfray render`: MESH to the OpenEXR file PATH (and the PNG PREVIEW) band by band; returns the stats."""
    opts = render_options(scheduler, options, aov=aov, **kw)
    r = Renderer(mesh, device, precision=opts.precision, max_steps=opts.max_steps)
    return r.render_to_file(path, camera, tf, preview=preview, repeat=repeat, options=opts)


def surface_from(mesh, precision, opts: RenderOptions):
    """The opaque surface (surfaces.Surface or None) of OPTS' surface, surface_color, walls and walls_where;
    walls need MESH, the vfray.Mesh (its point arrays), prepared in PRECISION."""
    from . import surfaces

    color = surfaces.DEFAULT_COLOR if opts.surface_color is None else tuple(opts.surface_color)
    parts = [surfaces.as_surface(opts.surface, color)] if opts.surface is not None else []
    if opts.walls or opts.walls_where is not None:
        from . import walls

        if mesh is None:
            raise UsageError("walls need the vfray.Mesh (its point arrays), not a prepared TetMesh")
        w = walls.surface_for(mesh, walls=True, where=opts.walls_where, precision=precision)
        parts.append(surfaces.Surface(w.vertices, w.triangles, color, (w.rule,)))
    return surfaces.Surface.join(parts, color) if parts else None
