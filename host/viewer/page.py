"""The viewer's trame page: the image (trame-rca: drag to orbit, shift-drag to pan, wheel to zoom), a drawer
with the array, colormap, colour-opacity editor over the array's histogram, unit distance, projection, views,
walls, precision and scheduler, a stats line, "save" and "copy command". The server runs on a thread of its
own with its own event loop; frames come from a FrameSource thread and are pushed through that loop. Every
tab shares the one state (trame's)."""

from __future__ import annotations

import asyncio
import collections
import dataclasses
import os
import secrets
import threading
import time

import numpy as np

from .frames import FrameSource
from .state import CMAPS, VIEW_NAMES, ViewError, ViewState

WHEEL_STEP = 1.1   # zoom per wheel notch
HIST_BINS = 64


class _Area:
    """What trame-rca drives (its RemoteControlledAreaProtocol): mouse events turned into camera verbs."""

    def __init__(self, viewer):
        self.viewer, self.drag, self.last = viewer, None, None

    @property
    def img_cols_rows(self):
        f = self.viewer.frames.last
        return (f.rgb, f.rgb.shape[1], f.rgb.shape[0]) if f is not None else (np.zeros((1, 1, 3), np.uint8), 1, 1)

    def process_resize_event(self, width, height) -> None:
        """The frame keeps its --width/--height (the command line reproduces it); the page scales the image."""

    def process_interaction_event(self, event: dict) -> None:
        """vtk.js's events as trame-rca sends them: x, y in the area's pixels from its bottom left; a drag's
        pixels are scaled to the frame's (the page shows the frame scaled to the area)."""
        kind = event.get("type", "")
        cam, w, h = self.viewer.view.camera, float(event.get("w", 0) or 0), float(event.get("h", 0) or 0)
        scale = max(cam.width / w, cam.height / h) if w > 0 and h > 0 else 1.0   # object-fit: contain
        x, y = float(event.get("x", 0) or 0) * scale, float(event.get("y", 0) or 0) * scale
        if kind == "LeftButtonPress":
            self.drag, self.last = ("pan" if event.get("shiftKey") else "orbit"), (x, y)
        elif kind == "LeftButtonRelease":
            self.drag = None
            self.viewer.frames.request(False)
        elif kind == "MouseMove" and self.drag and self.last is not None:
            dx, dy = x - self.last[0], y - self.last[1]
            self.last = (x, y)
            self.viewer.apply(lambda s: s.pan(dx, dy) if self.drag == "pan" else s.orbit(dx, dy), interactive=True)
        elif kind == "MouseWheel":   # StartMouseWheel comes with the first notch's MouseWheel: not counted twice
            spin = float(event.get("spinY", 0) or 0)
            self.viewer.apply(lambda s: s.zoom(WHEEL_STEP ** -np.clip(spin, -10, 10)), interactive=True)


class _Scheduler:
    """trame-rca's render scheduler protocol over the FrameSource: frames are pushed when the thread has them."""

    def __init__(self, area, viewer):
        self._rca, self.viewer, self._push, self.target_fps = area, viewer, None, 30.0

    @property
    def rca(self):
        return self._rca

    def set_push_callback(self, callback) -> None:
        self._push = callback

    def schedule_render(self) -> None:
        self.viewer.frames.request(False)

    async def close(self) -> None:
        self.viewer.frames.stop()

    def reset(self) -> None:
        self.viewer.frames.request(False)


class Viewer:
    """The page over RENDERER (holding SOURCE's mesh) showing STATE; `start()` serves it on HOST:PORT (0: a
    free port) with a new secret; `url` is where to open it, `stop()` ends the server and the frame thread."""

    def __init__(self, renderer, state: ViewState, *, host: str = "127.0.0.1", port: int = 0, name: str = "vfray"):
        from trame.app import get_server

        self.renderer, self.view, self.host, self.port = renderer, state, host, int(port)
        self.secret = secrets.token_urlsafe(24)
        self._trame_args()
        self.server = get_server(f"{name}-{id(self)}", client_type="vue3")
        self.lock = threading.RLock()
        self.loop = None
        self.ready = threading.Event()
        self.url = None
        self.handler = None   # trame-rca's view adapter, once the server is ready
        self._thread = None
        self._shown = collections.deque(maxlen=32)   # when the last frames were pushed: the fps shown
        self.frames = FrameSource(self.snapshot, self._on_frame, self._on_error)
        self.area = _Area(self)
        self._build()

    # -- state ---------------------------------------------------------------------------------------
    def snapshot(self):
        with self.lock:
            v = self.view
            return v.version, self.renderer, v.camera, v.transfer_function(), v.options

    def apply(self, change, interactive: bool = False) -> bool:
        """CHANGE(view state) under the lock; a ViewError is shown on the page and nothing changes."""
        try:
            with self.lock:
                change(self.view)
        except ViewError as exc:
            self._message(str(exc))
            return False
        self.request(interactive)
        return True

    def request(self, interactive: bool = False) -> None:
        """A frame of the newest state; the page learns that state's version (`latest`; `shown` is the version
        of the frame on screen: a page, or a test, knows when what it asked for is shown)."""
        with self.lock:
            version = self.view.version

        def tell():
            with self.server.state:
                self.server.state.latest = version
        self._call(tell)
        self.frames.request(interactive)

    def _call(self, fn, *args):
        if self.loop is not None and self.loop.is_running():
            self.loop.call_soon_threadsafe(fn, *args)

    def _message(self, text: str) -> None:
        def show():
            with self.server.state:
                self.server.state.message = text
        self._call(show)

    def _on_error(self, text: str) -> None:
        self._message(f"render failed (the last good frame stays): {text}")

    def _on_frame(self, frame) -> None:
        from trame_rca.encoders import RcaImageEncoder

        content, meta, _ = RcaImageEncoder("jpeg").encode(frame.rgb, frame.rgb.shape[1], frame.rgb.shape[0],
                                                          90 if frame.full else 60)
        st = frame.stats
        steps = st.get("steps_per_s", 0.0)
        now = time.monotonic()
        self._shown.append(now)
        recent = [t for t in self._shown if now - t <= 1.0]   # frames shown in the last second
        fps = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 1 else 1 / max(frame.seconds, 1e-6)
        line = (f"{frame.rgb.shape[1]}x{frame.rgb.shape[0]} {'full' if frame.full else f'1/{frame.scale}'} "
                f"{frame.seconds * 1e3:.0f} ms, {st.get('rays', 0):,} rays, {steps / 1e6:.1f} M cell steps/s, "
                f"{fps:.1f} fps")
        with self.lock:   # the line of this frame's state: none when a newer state is on its way
            command = self.view.command_text() if frame.full and frame.version == self.view.version else None

        def push():
            if self.handler is not None:
                self.handler.push(content, meta)
            with self.server.state:
                self.server.state.update(stats=line, frames=self.frames.frames, full=frame.full,
                                         shown=frame.version)
                if frame.full:
                    self.server.state.message = ""
                if command is not None:
                    self.server.state.command = command
        self._call(push)

    # -- the page ------------------------------------------------------------------------------------
    def _build(self) -> None:
        from trame.ui.vuetify3 import SinglePageWithDrawerLayout
        from trame.widgets import html, rca
        from trame.widgets import vuetify3 as v3
        from trame_color_opacity_editor.widgets import ColorOpacityEditor

        s, ctrl, view = self.server.state, self.server.controller, self.view
        hist, edges = np.histogram(self.renderer.tet_mesh.values, bins=HIST_BINS, range=view.range)
        s.update(message="", stats="waiting for the first frame", frames=0, full=False, command="", latest=0,
                 shown=-1, array=view.source.scalar or self.renderer.tet_mesh.scalar_name, arrays=list(view.arrays),
                 cmap=view.cmap, cmaps=list(CMAPS), unit_distance=view.unit_distance,
                 perspective=view.camera.perspective, walls=view.options.walls,
                 precision=self.renderer.precision.name, precisions=["single", "double"],
                 scheduler=view.options.scheduler, schedulers=_scheduler_names(), time_steps=view.time_steps,
                 time_step=self.renderer.mesh.raw.info.get("time_step", 0), **self._tf_state(hist, edges))
        s.change("color_nodes")(lambda color_nodes, **_: self.apply(lambda v: v.set_color_nodes(color_nodes)))
        s.change("opacity_nodes")(lambda opacity_nodes, **_: self.apply(lambda v: v.set_opacity_nodes(opacity_nodes)))
        s.change("unit_distance")(lambda unit_distance, **_: self.apply(lambda v: v.set_unit_distance(unit_distance)))
        s.change("cmap")(lambda cmap, **_: self._cmap(cmap))
        s.change("array")(lambda array, **_: self._array(array))
        s.change("time_step")(lambda time_step, **_: self._time_step(time_step))
        s.change("perspective")(lambda perspective, **_: self.apply(lambda v: v.projection(bool(perspective))))
        s.change("walls")(lambda walls, **_: self.apply(lambda v: v.set_options(walls=bool(walls))))
        lo, hi = self.renderer.tet_mesh.bounds
        s.update(shade=False, iso_on=False, iso_value=float(np.mean(view.range)), iso_lo=float(view.range[0]),
                 iso_hi=float(view.range[1]), clip_on=False, clip_at=float((lo[0] + hi[0]) / 2), clip_lo=float(lo[0]),
                 clip_hi=float(hi[0]))
        s.change("shade", "iso_on", "iso_value", "clip_on", "clip_at")(self._look)
        s.change("scheduler")(lambda scheduler, **_: self.apply(lambda v: v.set_options(scheduler=scheduler)))
        s.change("precision")(lambda precision, **_: self._precision(precision))
        ctrl.view_named = lambda name: self.apply(lambda v: v.view(name, self.renderer.tet_mesh))
        ctrl.view_reset = lambda: self.apply(lambda v: v.reset())
        self.server.trigger("save_png")(lambda: self._save("png"))
        self.server.trigger("save_exr")(lambda: self._save("exr"))
        self.server.trigger("save_tf")(lambda: self._save("tf"))
        ctrl.on_server_ready.add(self._ready)

        with SinglePageWithDrawerLayout(self.server, full_height=True) as layout:
            layout.title.set_text("vfray view")
            with layout.toolbar:
                v3.VSpacer()
                html.Span("{{ stats }}", classes="text-caption mx-2", id="vfray-stats")
                v3.VBtn("reset", click=ctrl.view_reset, id="vfray-reset")
                for kind, file, mime in (("png", "view.png", "image/png"), ("exr", "view.exr", "image/x-exr"),
                                         ("tf", "tf.json", "application/json")):   # the browser downloads them
                    v3.VBtn(kind, click=f"utils.download('{file}', trigger('save_{kind}'), '{mime}')",
                            id=f"vfray-save-{kind}")
                v3.VBtn("copy command", id="vfray-copy",
                        click="window.navigator.clipboard && window.navigator.clipboard.writeText(command)")
            with layout.drawer as drawer:
                drawer.width = 380
                with v3.VContainer(classes="pa-2"):
                    v3.VSelect(label="array", v_model=("array",), items=("arrays",), density="compact",
                               id="vfray-array")
                    v3.VSelect(label="colormap", v_model=("cmap",), items=("cmaps",), density="compact",
                               id="vfray-cmap")
                    v3.VSlider(label="time step", v_model_number=("time_step",), v_if="time_steps > 1", min=0,
                               max=("time_steps - 1",), step=1, thumb_label=True, density="compact",
                               id="vfray-time-step")
                    ColorOpacityEditor(colorNodes=("color_nodes",), opacityNodes=("opacity_nodes",),
                                       v_model_colorNodes=("color_nodes",), v_model_opacityNodes=("opacity_nodes",),
                                       histograms=("histograms",), scalar_range=("scalar_range",),
                                       histograms_range=("histograms_range",), show_histograms=True,
                                       style="width: 100%; height: 160px;", id="vfray-editor")
                    v3.VTextField(label="opacity unit distance", v_model_number=("unit_distance",), type="number",
                                  density="compact")
                    with v3.VBtnToggle(density="compact", classes="flex-wrap"):
                        for name in VIEW_NAMES:   # vfray.views' names
                            v3.VBtn(name, click=(ctrl.view_named, f"['{name}']"), size="small")
                    v3.VSwitch(label="perspective", v_model=("perspective",), density="compact")
                    v3.VSwitch(label="walls", v_model=("walls",), density="compact")
                    v3.VSwitch(label="shade", v_model=("shade",), density="compact", id="vfray-shade")
                    v3.VSwitch(label="isosurface", v_model=("iso_on",), density="compact", id="vfray-iso")
                    v3.VSlider(label="isovalue", v_model_number=("iso_value",), v_if="iso_on", min=("iso_lo",),
                               max=("iso_hi",), step=("(iso_hi - iso_lo) / 200",), density="compact")
                    v3.VSwitch(label="clip (keep x <=)", v_model=("clip_on",), density="compact", id="vfray-clip")
                    v3.VSlider(label="clip x", v_model_number=("clip_at",), v_if="clip_on", min=("clip_lo",),
                               max=("clip_hi",), step=("(clip_hi - clip_lo) / 200",), density="compact")
                    v3.VSelect(label="scheduler", v_model=("scheduler",), items=("schedulers",), density="compact")
                    v3.VSelect(label="precision", v_model=("precision",), items=("precisions",), density="compact",
                               id="vfray-precision")
                    v3.VTextarea(label="vfray render ...", v_model=("command",), readonly=True, rows=4,
                                 density="compact", id="vfray-command")
            with layout.content:
                html.Div("{{ message }}", v_show="message", classes="text-error pa-1", id="vfray-message")
                with html.Div(style="position: relative; width: 100%; height: 100%;"):
                    self.rca = rca.RemoteControlledArea(
                        name="view", display="image", send_mouse_move=True, id="vfray-image",
                        image_style=("{ objectFit: 'contain', width: '100%', height: '100%' }",))

    def _tf_state(self, hist=None, edges=None) -> dict:
        v = self.view
        out = {"color_nodes": [[float(r[0]), [float(c) for c in r[1:]]] for r in v.color],
               "opacity_nodes": [[float(s), float(o)] for s, o in v.opacity], "scalar_range": list(v.range)}
        if hist is not None:
            mid = 0.5 * (edges[1:] + edges[:-1])
            # log counts: a few huge bins would flatten the rest
            y = np.log1p(hist.astype(np.float64))
            out.update(histograms=[[float(a), float(b)] for a, b in zip(mid, y)],
                       histograms_range=[0.0, float(max(y.max(), 1.0))])
        return out

    def _look(self, shade, iso_on, iso_value, clip_on, clip_at, **_) -> None:
        """The shade, isosurface and clip controls: every value the page sent checked (ViewState.set_look)."""
        self.apply(lambda v: v.set_look(shade=bool(shade), iso=iso_value if iso_on else None,
                                        clip=clip_at if clip_on else None))

    def _cmap(self, name) -> None:
        if self.apply(lambda v: v.set_cmap(name)):
            with self.server.state:
                self.server.state.color_nodes = self._tf_state()["color_nodes"]

    def _array(self, name) -> None:
        with self.lock:
            if name == (self.view.source.scalar or self.renderer.tet_mesh.scalar_name):
                return

        def swap():
            if name not in self.view.arrays:
                raise ViewError(f"unknown array {name!r}")
            self.view.set_array(name, self.renderer.set_scalar(name))
            return True
        self._new_values(swap)

    def _time_step(self, k) -> None:
        def swap():
            step = self.view.time_step(k)
            if step == self.renderer.mesh.raw.info.get("time_step"):
                return False
            # the file read again at that step: the same cells, other values
            self.view.set_time_step(step, self.renderer.set_values(
                dataclasses.replace(self.view.source, time_step=step).load()))
            return True
        self._new_values(swap)

    def _new_values(self, swap) -> None:
        """SWAP() the device's values (another array or time step) and the view's nodes, under the lock; it
        returns whether anything changed. A refusal (ViewError, or the device's) is shown and the state stays."""
        try:
            with self.lock:
                if not swap():
                    return
                tet = self.renderer.tet_mesh
        except Exception as exc:
            self._message(str(exc).splitlines()[0])
            with self.lock, self.server.state:   # the menus back on what is shown
                self.server.state.update(array=self.view.source.scalar or self.renderer.tet_mesh.scalar_name,
                                         time_step=self.renderer.mesh.raw.info.get("time_step", 0))
            return
        hist, edges = np.histogram(tet.values, bins=HIST_BINS, range=self.view.range)
        with self.server.state:
            self.server.state.update(**self._tf_state(hist, edges))
        self.request(False)

    def _precision(self, name) -> None:
        """Another precision: a Renderer of the current mesh in it on the same devices (prepared and uploaded
        anew: the precision is the device mesh's), swapped in with the options that name it."""
        from .. import api

        with self.lock:
            if name == self.renderer.precision.name:
                return
            mesh, devices = self.renderer.mesh, [p.device for p in self.renderer.pipelines]
        try:
            if name not in ("single", "double"):
                raise ViewError(f"precision must be single or double, not {name!r}")
            renderer = api.Renderer(mesh, devices, precision=name)
            with self.lock:
                self.renderer = renderer
                self.view.set_options(precision=name)
        except Exception as exc:   # a device without float64: shown, the old renderer kept
            self._message(str(exc).splitlines()[0])
            return
        self.request(False)

    def _save(self, kind: str):
        """The download's bytes: a full-resolution render of the current view (PNG or EXR) or the TF's JSON."""
        from ..scene import tf_json

        if kind == "tf":
            with self.lock:
                return self.server.protocol.addAttachment(tf_json(self.view.transfer_function()).encode())
        _, renderer, camera, tf, options = self.snapshot()
        img = renderer.render(camera, tf, options=options)
        return self.server.protocol.addAttachment(img.to_bytes(kind))   # made in memory: nothing on disk

    # -- serving -------------------------------------------------------------------------------------
    def _ready(self, **_) -> None:
        from trame_rca.view_adapter import RcaViewAdapter

        self.handler = RcaViewAdapter(self.area, "view", scheduler=_Scheduler(self.area, self))
        self.server.controller.rc_area_register(self.handler)
        self.url = f"http://{self.host}:{self.server.port}/?secret={self.secret}"
        self.ready.set()
        self.request(False)

    def _trame_args(self) -> None:
        # trame parses these, never vfray's argv; `=`: a secret may start with "-"
        os.environ["TRAME_ARGS"] = f"--authKey={self.secret}"

    def start(self, timeout: float = 60.0) -> str:
        """Serve on a thread of its own; returns the URL (with the secret) once the server listens."""
        self._trame_args()   # again: another viewer made since may have set its own
        failed = []

        def run():
            self.loop = asyncio.new_event_loop()
            asyncio.set_event_loop(self.loop)
            try:
                self.server.start(port=self.port, host=self.host, thread=True, open_browser=False,
                                  show_connection_info=False, disable_logging=True, timeout=0)
            except BaseException as exc:   # argparse's SystemExit too: said by start(), not lost in the thread
                failed.append(exc)
                self.ready.set()
            finally:
                self.loop.run_until_complete(self.loop.shutdown_default_executor())   # no thread left behind
                self.loop.close()
        self._thread = threading.Thread(target=run, name="vfray-view-server", daemon=True)
        self._thread.start()
        if not self.ready.wait(timeout) or failed:
            self.frames.stop()
            why = f": {type(failed[0]).__name__} {failed[0]}" if failed else f" in {timeout:g} s"
            raise ViewError(f"the viewer's server did not start on {self.host}:{self.port}{why}")
        return self.url

    def stop(self, timeout: float = 10.0) -> None:
        """End the frame thread and the server; returns when both have ended."""
        self.frames.stop(timeout)
        if self.loop is not None and self.loop.is_running():
            asyncio.run_coroutine_threadsafe(self.server.stop(), self.loop)
        if self._thread is not None:
            self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()


def _scheduler_names() -> list:
    from ..schedulers import names

    return list(names())

