"""`vfray view`: a volume explored in the browser, rendered exactly by vfray on the server (vfray[view]: trame).
Three layers, each testable alone: state.py (the view as a plain value), frames.py (the render thread),
page.py (the trame page). `vfray.view(mesh)` serves the page in the background and returns a handle."""

from __future__ import annotations

import atexit
import math
import warnings

from ..errors import UsageError

EXTRA = "the viewer needs vfray[view]: pip install 'vfray[view]' (trame, trame-vuetify, trame-rca, " \
        "trame-color-opacity-editor)"
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def check_installed() -> None:
    """A UsageError naming the extra when trame's packages are missing."""
    import importlib.util

    for module in ("trame", "trame_vuetify", "trame_rca", "trame_color_opacity_editor"):
        if importlib.util.find_spec(module) is None:
            raise UsageError(EXTRA, f"no module {module}")


class ViewHandle:
    """A running viewer: `url` (with its secret), `stop()`; it stops with the interpreter too."""

    def __init__(self, viewer):
        self.viewer, self.url = viewer, viewer.url
        atexit.register(self.stop)

    @property
    def state(self):
        return self.viewer.view

    def stop(self) -> None:
        self.viewer.stop()
        atexit.unregister(self.stop)

    def __repr__(self) -> str:
        return f"vfray.view({self.url})"


def view(mesh, *, scalar: str | None = None, device=None, width: int = 512, height: int = 512,
         host: str = "127.0.0.1", port: int = 0, options=None, camera=None, tf=None,
         open_browser: bool = False) -> ViewHandle:
    """Serve MESH (a path, a vfray.scene.MeshSource, or a vfray.Mesh read from a file) in the browser page, in
    the background: on HOST:PORT (0: a free port). OPTIONS a vfray.RenderOptions (default: scheduler ray);
    CAMERA the first view (default: 'auto', WIDTH x HEIGHT); TF a TransferFunction whose tables replace the
    default nodes."""
    check_installed()
    from .. import api
    from ..options import RenderOptions
    from ..scene import MeshSource

    if isinstance(mesh, MeshSource):
        source, m = mesh, mesh.load()
    elif isinstance(mesh, api.Mesh):
        source, m = MeshSource(str(mesh.source), scalar=mesh.scalar_name), mesh
    else:
        source = MeshSource(str(mesh), scalar=scalar)
        m = source.load()
    options = options or RenderOptions.of("ray")
    r = api.Renderer(m, device, precision=options.precision)
    camera = camera or api.Camera.view(r.tet_mesh, "auto", width, height)
    return serve(r, source, camera, tf, options, host=host, port=port, open_browser=open_browser)


def serve(renderer, source, camera, tf, options, *, host: str = "127.0.0.1", port: int = 0,
          open_browser: bool = False, warn: bool = True) -> ViewHandle:
    """The page over RENDERER (holding SOURCE's mesh) from CAMERA, with TF (None: the default nodes) and the
    render OPTIONS: `vfray view` and vfray.view. A HOST other than this machine's loopback warns: anyone who
    reaches it and holds the URL's secret sees the page (unless not WARN: the command line says so itself)."""
    from .page import Viewer
    from .state import ViewState, array_names

    if warn and host not in LOCAL_HOSTS:
        warnings.warn(f"vfray view on {host}: other machines can reach the page (its URL's secret guards it)",
                      UserWarning, stacklevel=3)
    raw = renderer.mesh.raw
    state = ViewState.for_mesh(source, renderer.tet_mesh, arrays=array_names(raw), options=options, camera=camera,
                               time_steps=raw.info.get("time_steps", 0))
    if tf is not None:   # its opacities read back from the extinction: o = 1 - exp(-tau D)
        state.set_color_nodes(tf.color.tolist())
        state.set_opacity_nodes([[s, -math.expm1(-t * state.unit_distance)] for s, t in tf.extinction])
    v = Viewer(renderer, state, host=host, port=port)
    v.start()
    if open_browser:
        import webbrowser

        webbrowser.open(v.url)
    return ViewHandle(v)
