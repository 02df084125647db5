"""The per-frame pipeline, one method per stage of the paper: visible faces, bounding boxes, scan conversion,
traversal (the scheduler's), compositing, statistics."""

from __future__ import annotations

import collections
import copy
import dataclasses
import time

import numpy as np

from . import blocks, composite, kernels, layout, look, progress, stats, surfaces
from .camera import Camera
from .device import Device, open_device
from .errors import DeviceError
from .frame import BufferPool, BuildTraits, DeviceMesh, Fragments, Frame, TFTable, WholeFrame, device_points
from .schedulers import DEFAULT, FrameShape, Work, create
from .tf import TransferFunction

# Pixels per chunk of the device prefix sum (offsets_* in cl/vf_render.cl): 4096² is 65,536 chunks.
OFFSET_CHUNK = 256


@dataclasses.dataclass
class RenderResult:
    image: np.ndarray   # (H, W, 4) premultiplied RGBA, row 0 on top, in the precision's dtype (float32 or float64)
    stats: dict
    work: Work          # what the scheduler's work units did (per-unit cell steps and pixels)
    aovs: dict | None = None   # with aov: "depth" and "hit" (H, W) reals, "steps" and "fragments" (H, W) uint32


@dataclasses.dataclass
class _Scan:
    """What the scan conversion found: per visible face its box and visible-set size, per pixel its fragments
    (`frags` None when they would not fit the frame's budget: the band is split)."""

    bbox: np.ndarray
    bbox_buf: object
    face_count: np.ndarray
    face_count_buf: object
    rays: int              # pixels with at least one fragment
    max_depth: int         # the most fragments of one pixel
    n_frags: int
    frags: Fragments | None


@dataclasses.dataclass
class FramePlan:
    """A frame's stages shared by all its bands, done once: the camera, TF and statistics buffers, the
    projection, the visible faces and their frame-wide pixel boxes, and the band planner."""

    camera: Camera
    scheduler: object
    launcher: kernels.Launcher
    cam_buf: object
    tf: TFTable
    stats_buf: object
    mesh: DeviceMesh
    visible: np.ndarray
    visible_buf: object
    bbox: np.ndarray           # (nv, 4) pixel boxes in the frame (the bands' faces are those spanning them)
    planner: blocks.BandPlanner
    build_s: float
    t0: float                  # when the frame's stages began
    visible_s: float           # the visible faces and frame boxes
    aov: bool = False          # the bands' AOVs are read back too (AOVS)


@dataclasses.dataclass
class _Band:
    """One band's figures, summed over the bands into the frame's statistics."""

    rows: int
    scan: _Scan
    work: Work
    sched_stats: dict
    launcher: kernels.Launcher | None   # dropped when the band is done: its events keep the arrays read back
    timings: dict
    device_s: dict = dataclasses.field(default_factory=dict)
    launches: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    surf_c: object = None   # with a surface: its colour per pixel, composited behind the fragments

    def figures(self, keep_work: bool = True) -> _Band:
        """A done band as the frame keeps it, no buffers (they pin those a later band outgrows); no unkept work."""
        scan = dataclasses.replace(self.scan, bbox=self.scan.bbox[:0].copy(), bbox_buf=None,
                                   face_count=self.scan.face_count[:0].copy(), face_count_buf=None, frags=None)
        work = self.work if keep_work else dataclasses.replace(
            self.work, cell_steps=self.work.cell_steps[:0].copy(), pixels=self.work.pixels[:0].copy())
        return dataclasses.replace(self, scan=scan, work=work, launcher=None, surf_c=None)


class Pipeline:
    """A prepared mesh resident on one device, and the per-frame pipeline that renders it with any scheduler
    (the library's `vfray.Renderer` holds one per device)."""

    def __init__(self, mesh, device: Device, *, max_steps: int | None = None, defines: dict | None = None,
                 tet_words: int | None = None):
        import pyopencl as cl

        self.mesh = mesh
        self.device = device
        # the kernels' precision is the mesh's: prepare() rounded and oriented it in that precision
        self.precision = mesh.precision
        self.precision.check(device)
        self.ctx = device.context
        self.queue = device.queue
        ntets = int(mesh.tets.shape[0])
        # A straight line crosses a convex cell once, so no ray can take more steps than there are tets.
        max_steps = int(max_steps if max_steps is not None else max(ntets, 1))
        # The device holds the mesh centred on its bounding box (vfray.mesh centred it in float64 before rounding,
        # TetMesh.centred): its positions, and the depths and face planes made of them, keep their precision.
        shift = np.asarray(mesh.shift, np.float64)
        points = device_points(mesh)
        packed = layout.pack_tets(mesh.tets, mesh.nbr, len(points), words_per_tet=tet_words)
        bface = layout.boundary_table(mesh.tets, mesh.boundary)
        self.layout = dataclasses.replace(packed, words=None)   # its words live on the device from here on
        cells = None if mesh.cell_scalar is None else np.ascontiguousarray(mesh.cell_scalar, self.precision.dtype)
        self.device_mesh_bytes = (points.nbytes + packed.words.nbytes + bface.nbytes
                                  + (0 if cells is None else cells.nbytes))
        need = self.device_mesh_bytes
        if need > device.global_mem_bytes or max(points.nbytes, packed.words.nbytes) > device.max_alloc_bytes:
            raise DeviceError(f"mesh needs {need} bytes of device memory, the device has {device.global_mem_bytes}"
                              f" (largest buffer {device.max_alloc_bytes})", device.name)
        mf = cl.mem_flags
        upload = lambda a: cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a)  # noqa: E731
        self.device_mesh = DeviceMesh(points=upload(points), tets=upload(packed.words),
                                      bface=upload(bface if len(bface) else np.zeros((1, 4), np.int32)),
                                      max_steps=max_steps, host=mesh, shift=shift,
                                      cell_s=None if cells is None else upload(cells))
        self.n_points = len(points)
        self.n_boundary = len(bface)
        self.build_seconds = 0.0
        # added to every program: the mesh layout, and the caller's (e.g. the profiling knobs)
        cell = {} if cells is None else {"VF_CELL_DATA": True}   # piecewise-constant scalar per tet
        self.defines = {**packed.defines(), **self.precision.defines(), **cell, **(defines or {})}
        self.pool = BufferPool(device)
        self.aov = False   # set by plan(): whether the frame's programs keep what its AOVs need
        self.surface = None   # a surfaces.DeviceSurface while frames draw opaque surfaces (set_surface)
        self.clip = self.shade = self.iso = None   # clip planes, shading, isovalues while frames have them (set_look)

    def on_queue(self, device: Device) -> Pipeline:
        """This pipeline on DEVICE, another queue of its context (a SPEC named twice): the mesh uploaded once."""
        other = copy.copy(self)
        other.device, other.queue, other.pool, other.surface = device, device.queue, BufferPool(device), None
        return other   # its clip planes (one context) stay shared

    def set_surface(self, surface) -> None:
        """Draw SURFACE (a surfaces.Surface, or None) in the frames that follow; uploaded once per surface."""
        self.surface = surfaces.DeviceSurface.of(surface, self, self.surface)

    def set_look(self, planes=None, shade=None, iso=None) -> None:
        """From now on PLANES ((n, 4) world, keeping n.p <= D) cut every ray, SHADE (shade_params) lights it."""
        self.clip = look.DeviceTable.of(look.device_planes(planes, self.device_mesh.shift), self, self.clip, rows=1)
        self.shade, self.iso = shade, look.DeviceTable.of(iso, self, self.iso)   # the isovalues: look.iso_table

    def set_scalar(self, mesh) -> None:
        """MESH (this mesh with another array of the same kind) from now on: DeviceMesh.with_scalar."""
        self.mesh, self.device_mesh = mesh, self.device_mesh.with_scalar(self.queue, mesh)

    def camera_struct(self, camera: Camera) -> np.ndarray:
        return camera.device_struct(self.mesh.bounds, self.device_mesh.shift, self.precision)

    def device_bytes(self) -> int:
        """Device memory held now: the mesh and the reused frame buffers (the largest frame's so far)."""
        return int(self.device_mesh_bytes) + self.pool.nbytes()

    # -- programs -------------------------------------------------------------
    def traits(self) -> BuildTraits:
        """The device and the defines every program is built with now."""
        on = {"VF_AOV": self.aov, "VF_SURFACE": self.surface is not None, "VF_CLIP": self.clip is not None,
              "VF_SHADE": bool(self.shade), "VF_ISO": self.iso is not None}   # what the frame keeps and draws
        return BuildTraits(self.device, {**self.defines, **{k: True for k, v in on.items() if v}})

    def program(self, source: str, defines: dict | None = None):
        before = len(kernels.BUILD_SECONDS)
        prog = kernels.build(self.ctx, source, {**self.traits().defines, **(defines or {})})
        if len(kernels.BUILD_SECONDS) > before:
            self.build_seconds += list(kernels.BUILD_SECONDS.values())[-1]
        return prog

    def warm_build(self, scheduler) -> float:
        """Build every program the frame and SCHEDULER use; returns the seconds spent building."""
        t0 = self.build_seconds
        self.program("vf_render.cl")
        for source, defines in scheduler.programs(self.traits()):
            self.program(source, defines)
        return self.build_seconds - t0

    # -- one frame ------------------------------------------------------------
    def render(self, camera: Camera, tf: TransferFunction, scheduler, *, max_bytes: int | None = None,
               aov: bool = False) -> RenderResult:
        """The whole frame as one (H, W, 4) image: one band when it fits MAX_BYTES (default: the free memory);
        with AOV also its depth, steps and fragments (RenderResult.aovs)."""
        camera = camera.whole()
        whole = WholeFrame(camera, self.precision.dtype, aov)
        plan = self.plan(camera, tf, scheduler, max_bytes, sink_bytes=whole.nbytes, aov=aov)
        result = self.render_bands(plan, whole.keep)
        result.image, result.aovs = whole.image, whole.aovs
        return result

    def plan(self, camera: Camera, tf: TransferFunction, scheduler, max_bytes: int | None = None, *,
             sink_bytes: int = 0, aov: bool = False, workers: int = 1) -> FramePlan:
        """The stages every band shares, and the budget the bands are cut to (MAX_BYTES, SINK_BYTES held by
        whoever takes the bands); raises BudgetError, before any traversal, when not even 16 rows fit. With
        AOV the bands' depth, steps and fragments are read back too (the sink gets them as a third argument)."""
        camera = camera.whole()
        self.aov = bool(aov)
        launcher = kernels.Launcher(self.queue)
        build_s = self.warm_build(scheduler)
        t0 = time.perf_counter()
        cam_host = self.camera_struct(camera)
        cam_buf = self.pool.buffer(cam_host.nbytes, cam_host)
        bs, bv = tf.breakpoints(self.precision.dtype)
        tf_table = TFTable(breaks=self.pool.buffer(bs.nbytes, bs), values=self.pool.buffer(bv.nbytes, bv),
                           count=len(bs))
        stats_buf = self.pool.buffer(4 * stats.NSTATS, np.zeros(stats.NSTATS, np.int32))
        mesh = self.projection(launcher, camera, cam_buf)
        visible, vis_buf = self.visible_faces(launcher, cam_buf)
        nv = len(visible)
        bbox = np.zeros((nv, 4), np.int32)
        if nv:
            launcher.read("readback", bbox, self.bounding_boxes(launcher, cam_buf, vis_buf, nv))
        pool = self.pool.sizes()
        budget = blocks.make_budget(self.device, self.device_mesh_bytes, nv, max_bytes, sink_bytes=sink_bytes,
                                    pool_bytes=self.pool.nbytes(), pool_pixels=pool.get("pix_count", 0) // 4,
                                    pool_frags=pool.get("frag_c", 0) // self.precision.vec4_bytes,
                                    real_bytes=self.precision.real_bytes, aov=bool(aov),
                                    surface_bytes=0 if self.surface is None else self.surface.nbytes, workers=workers,
                                    footprint=scheduler.footprint(FrameShape.of(camera, nv, self.device)))
        planner = blocks.BandPlanner(budget, camera.width, camera.height,
                                     blocks.fragment_bound(bbox, camera.height))
        plan = FramePlan(camera=camera, scheduler=scheduler, launcher=launcher, cam_buf=cam_buf, tf=tf_table,
                         stats_buf=stats_buf, mesh=mesh, visible=visible, visible_buf=vis_buf, bbox=bbox,
                         planner=planner, build_s=build_s, t0=t0, visible_s=0.0, aov=bool(aov))
        self.check_bands(plan)
        plan.visible_s = time.perf_counter() - t0
        return plan

    def check_bands(self, plan: FramePlan) -> None:
        """Every band starts on a multiple of 16 rows, so the frame can be cut into bands if each 16-row band
        fits.  Those that may not by the fragment bound are scanned now (no traversal): one that does not
        fit raises BudgetError here, before any band is rendered or any output exists."""
        W, H = plan.camera.width, plan.camera.height
        starts = np.arange(0, H, blocks.ZIP_LINES)
        rows = np.minimum(blocks.ZIP_LINES, H - starts)
        budget = plan.planner.budget
        doubtful = ~budget.fits(W, rows, [plan.planner.bound(int(r0), int(n)) for r0, n in zip(starts, rows)])
        for r0, n in zip(starts[doubtful], rows[doubtful]):
            frags = self.band(plan, int(r0), int(n), scan_only=True).scan.n_frags
            if not budget.make_room(W, int(n), frags):
                raise budget.no_fit(W, int(n), frags)

    def render_bands(self, plan: FramePlan, sink, *, keep_work: bool = True, blocks=None, finish=None
                     ) -> RenderResult:
        """Render PLAN's frame band by band, handing each whole band to SINK(row0, (rows, W, 4) image) in row
        order; the result's image is None, its statistics and work those of the whole frame.  Without
        KEEP_WORK the work record holds no per-unit arrays (they grow with the frame's ray segments).  BLOCKS
        (an iterable of image blocks (row0, rows), rows a multiple of 16 but the frame's last) renders only
        those, each cut into bands, with no progress; FINISH replaces finish_band (vfray.parallel.mpi_data)."""
        H = plan.camera.height
        # rows done, redrawn on a terminal; in a log, one line a band once the frame has a second
        quiet = progress.QUIET or blocks is not None
        bar = progress.Progress("render", H, enabled=False if quiet else None, notes=not quiet, unit="rows")
        bands, splits = [], 0
        for b0, bn in [(0, H)] if blocks is None else blocks:
            row0 = b0
            while row0 < b0 + bn:
                rows = min(plan.planner.next_rows(row0), b0 + bn - row0)
                redone_s = 0.0
                while True:
                    band = self.band(plan, row0, rows)
                    plan.planner.observe(row0, rows, band.scan.n_frags)
                    if band.scan.frags is not None:
                        plan.planner.budget.grown(rows * plan.camera.width, band.scan.n_frags)
                        break
                    rows = plan.planner.split(row0, rows, band.scan.n_frags)   # scanned only: nothing emitted
                    splits += 1
                    redone_s += band.timings["scan"]
                band.timings["scan"] += redone_s
                image, extra = (finish or self.finish_band)(plan, band)
                sink(row0, image, extra)
                bands.append(band.figures(keep_work))
                del image, extra, band   # before the next band's buffers are allocated
                row0 += rows
                bar.update(row0, f"{len(bands)} band(s)")
                if row0 < H or len(bands) > 1:
                    bar.note(f"band {len(bands)}: rows {row0 - rows}-{row0 - 1}")
        bar.close()
        dev_stats = np.empty(stats.NSTATS, np.int32)
        plan.launcher.read("readback", dev_stats, plan.stats_buf)
        return RenderResult(None, stats.frame_statistics(plan, bands, splits, dev_stats), stats.frame_work(bands))

    def band(self, plan: FramePlan, row0: int, rows: int, *, scan_only: bool = False) -> _Band:
        """Rows row0 .. row0 + rows: its faces (those whose frame box spans them), bounding boxes and scan; when
        its fragments fit (and not SCAN_ONLY), the traversal too."""
        launcher = kernels.Launcher(self.queue)
        t = [time.perf_counter()]
        camera = plan.camera.band(row0, rows)
        cam_host = self.camera_struct(camera)
        cam_buf = self.pool.buffer(cam_host.nbytes, cam_host)
        if rows == plan.camera.height:
            visible, vis_buf = plan.visible, plan.visible_buf
        else:  # the frame's faces clipped to the band (sorted still: a subsequence)
            visible = plan.visible[(plan.bbox[:, 1] < row0 + rows) & (plan.bbox[:, 3] > row0)]
            vis_buf = self.pool.pooled("band_visible", 4 * max(len(visible), 1))
            if len(visible):
                launcher.upload("upload", vis_buf, visible)
        W = camera.width
        scan = self.scan_conversion(launcher, cam_buf, camera, plan.mesh, vis_buf, len(visible),
                                    lambda n: not scan_only and bool(plan.planner.budget.fits(W, rows, n)))
        t.append(time.perf_counter())
        band = _Band(rows, scan, Work.empty(), {}, launcher, {"scan": t[1] - t[0]})
        if scan.frags is None:
            return band
        if self.surface is not None:   # the rays' far ends: the surface's first hits
            surf_t, band.surf_c = self.surface.hits(launcher, cam_buf, camera)
            scan.frags = dataclasses.replace(scan.frags, surf_t=surf_t)
        if self.clip is not None or self.shade or self.iso is not None:   # the rays' own limits, light, layers
            scan.frags = dataclasses.replace(scan.frags, look=look.frag_args(self))
        frame = Frame(camera=camera, cam_buf=cam_buf, cam_struct=cam_host, mesh=plan.mesh, tf=plan.tf,
                      frags=scan.frags, visible=visible, visible_buf=vis_buf, bbox=scan.bbox, bbox_buf=scan.bbox_buf,
                      face_count=scan.face_count, face_count_buf=scan.face_count_buf, stats_buf=plan.stats_buf,
                      device=self.device, launcher=launcher, pool=self.pool, build=self.program,
                      traits=self.traits())
        band.work, band.sched_stats = self.traversal(frame, plan.scheduler)
        band.timings["traverse"] = time.perf_counter() - t[1]
        return band

    def finish_band(self, plan: FramePlan, band: _Band):
        """The band's compositing, image and AOVs read back (vfray.composite.finish), its timings and launches."""
        image, extra, (t_composite, t_readback) = composite.finish(self, plan, band)
        band.timings.update(composite=t_composite, readback=t_readback)
        band.device_s, band.launches = band.launcher.device_seconds(), collections.Counter(band.launcher.counts)
        band.launcher = None
        return image, extra

    def projection(self, launcher, camera: Camera, cam_buf) -> DeviceMesh:
        """The mesh the frame's traversal reads: in orthographic frames every vertex projected once
        into the camera frame (cl/vf_camera.h: the rays then read them as projected), else the world
        positions."""
        dm = self.device_mesh
        if camera.perspective:
            return dm
        n = self.n_points
        proj = self.pool.pooled("projected", self.precision.vec4_bytes * max(n, 1))
        launcher.launch("project", kernels.kernel(self.program("vf_render.cl"), "project_vertices"), _round(n, 64), 64,
                        cam_buf, dm.points, np.int32(n), proj)
        return dataclasses.replace(dm, points=proj)

    def visible_faces(self, launcher, cam_buf) -> tuple[np.ndarray, object]:
        """Kernel 1 (seed §5.1): the external faces a ray may enter (indices into the bface table), sorted,
        on the host and the device."""
        nb = self.n_boundary
        vis_buf = self.pool.pooled("visible", 4 * nb)
        nvis_buf = self.pool.buffer(4, np.zeros(1, np.int32))
        if nb:
            dm = self.device_mesh
            launcher.launch("visible_faces", kernels.kernel(self.program("vf_render.cl"), "visible_faces"),
                            _round(nb, 64), 64, cam_buf, dm.points, dm.bface, np.int32(nb), vis_buf, nvis_buf)
        nvis = np.zeros(1, np.int32)
        launcher.read("readback", nvis, nvis_buf)
        visible = np.zeros(int(nvis[0]), np.int32)
        if len(visible):
            launcher.read("readback", visible, vis_buf)
            visible.sort()  # atomics appended in any order; sorted lists make every stat reproducible
            launcher.upload("upload", vis_buf, visible)
        return visible, vis_buf

    def bounding_boxes(self, launcher, cam_buf, vis_buf, nv: int):
        """Kernel 2 (seed §5.1): each visible face's conservative pixel box (from the world positions)."""
        bbox_buf = self.pool.pooled("bbox", 16 * max(nv, 1))
        if nv:
            dm = self.device_mesh
            launcher.launch("bbox", kernels.kernel(self.program("vf_render.cl"), "face_bbox"), _round(nv, 64), 64,
                            cam_buf, dm.points, dm.bface, vis_buf, np.int32(nv), bbox_buf)
        return bbox_buf

    def scan_conversion(self, launcher, cam_buf, camera: Camera, mesh: DeviceMesh, vis_buf, nv: int, fits) -> _Scan:
        """Each visible face's visible set, counted per pixel and per face; the fragment slots from a device
        prefix sum (the host reads back per-face counts and three totals, nothing per pixel).  FITS(n) says
        whether n fragments fit the budget; if not, none are allocated."""
        W, H = camera.width, camera.height
        npix = W * H
        pool = self.pool
        prog = self.program("vf_render.cl")
        bbox_buf = self.bounding_boxes(launcher, cam_buf, vis_buf, nv)
        face_count_buf = pool.pooled("face_count", 4 * max(nv, 1))
        pix_count_buf = pool.pooled("pix_count", 4 * npix)
        launcher.fill("scan", pix_count_buf, np.int32(0), 4 * npix)
        if nv:
            launcher.launch("scan", kernels.kernel(prog, "scan_faces"), _round(nv, 16), 16,
                            cam_buf, mesh.points, mesh.bface, vis_buf, bbox_buf, np.int32(nv), np.int32(0),
                            pix_count_buf, face_count_buf, face_count_buf, bbox_buf)  # the last two: emit only
        nchunks = -(-npix // OFFSET_CHUNK)
        chunk_sum = pool.pooled("chunk_sum", 16 * nchunks)
        chunk_off = pool.pooled("chunk_off", 4 * nchunks)
        totals_buf = pool.pooled("totals", 32)
        pix_off_buf = pool.pooled("pix_off", 4 * npix)
        chunk = np.int32(OFFSET_CHUNK)
        launcher.launch("scan", kernels.kernel(prog, "offsets_chunks"), _round(nchunks, 64), 64, np.int32(npix), chunk,
                        pix_count_buf, chunk_sum)
        launcher.launch("scan", kernels.kernel(prog, "offsets_totals"), 1, 1, np.int32(nchunks), chunk_sum, chunk_off,
                        totals_buf)
        launcher.launch("scan", kernels.kernel(prog, "offsets_write"), _round(nchunks, 64), 64, np.int32(npix), chunk,
                        pix_count_buf, chunk_off, pix_off_buf)
        totals = np.empty(4, np.int64)
        launcher.read("readback", totals, totals_buf)
        bbox = np.zeros((nv, 4), np.int32)
        face_count = np.zeros(nv, np.int32)
        if nv:
            launcher.read("readback", bbox, bbox_buf)
            launcher.read("readback", face_count, face_count_buf)
        n_frags = int(totals[0])
        if not fits(n_frags):  # (offsets past 2^31 fragments are unusable: fits says no to them)
            self.queue.finish()
            return _Scan(bbox, bbox_buf, face_count, face_count_buf, int(totals[1]), int(totals[2]), n_frags, None)
        pix_fill_buf = pool.pooled("pix_fill", 4 * npix)
        launcher.fill("scan", pix_fill_buf, np.int32(0), 4 * npix)
        nf = max(n_frags, 1)
        frags = Fragments(pix_count=pix_count_buf, pix_off=pix_off_buf, pix_fill=pix_fill_buf,
                          color=pool.pooled("frag_c", self.precision.vec4_bytes * nf),
                          depth=pool.pooled("frag_z", self.precision.real_bytes * nf),
                          face=pool.pooled("frag_k", 4 * nf), count=n_frags,
                          steps=pool.pooled("frag_n", 4 * nf) if self.aov else None,
                          hits=pool.pooled("frag_h", self.precision.real_bytes * nf) if self.aov else None)
        self.queue.finish()
        return _Scan(bbox, bbox_buf, face_count, face_count_buf, int(totals[1]), int(totals[2]), n_frags, frags)

    def traversal(self, frame: Frame, scheduler) -> tuple[Work, dict]:
        """The scheduler casts every ray of every visible set (seed Algorithm 1) and writes its fragments."""
        work = scheduler.trace(frame) if frame.frags.count else Work.empty()
        sched_stats = scheduler.statistics(work, frame)
        self.queue.finish()
        return work, sched_stats

def _round(n: int, m: int) -> int:
    return -(-max(n, 1) // m) * m


def pipeline_for(mesh, device: Device) -> Pipeline:
    """MESH's (a TetMesh) pipeline on DEVICE, built once and kept on the mesh itself: no module-level cache
    holds meshes alive, so dropping a mesh frees its device buffers."""
    cache = mesh.__dict__.setdefault("_pipelines", {})
    key = device.device.int_ptr
    if key not in cache or cache[key].device is not device:
        cache[key] = Pipeline(mesh, device)
    return cache[key]


def render_prepared(mesh, camera: Camera, tf, scheduler, device=None, **params) -> RenderResult:
    """One frame of MESH, a prepared TetMesh (tests, the study): TF a TransferFunction or its dict, SCHEDULER
    a name (with PARAMS; None: vfray.schedulers.DEFAULT) or a scheduler object, DEVICE a SPEC or an open
    Device.  The public API is `vfray.render` (vfray.api)."""
    dev = device if isinstance(device, Device) else open_device(device)
    if scheduler is None or isinstance(scheduler, str):
        scheduler = create(scheduler or DEFAULT, **params)
    tf = TransferFunction.from_dict(tf) if isinstance(tf, dict) else tf
    return pipeline_for(mesh, dev).render(camera, tf, scheduler)
