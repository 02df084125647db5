"""A scene as one value, and back to the command line: the mesh's source (its file and reading options), the
camera, the transfer function and the render options turn into the `vfray render` line that reproduces the
frame bitwise (the transfer function inline as JSON, every float as the shortest text that parses back to
it). The command line's grammar is vfray.cli.grammar's alone: this module writes only flags it defines."""

from __future__ import annotations

import dataclasses
import json
import os
import shlex

from .camera import Camera
from .errors import UsageError
from .options import RenderOptions, float_text


@dataclasses.dataclass(frozen=True)
class MeshSource:
    """Where a mesh comes from and how it is read (vfray.load's arguments)."""

    path: str
    scalar: str | None = None
    q: str | None = None
    mode: str | None = None
    time_step: int | None = None
    weld: float | None = None
    nan_policy: str = "error"
    cell_to_point: bool = False
    order: str = "morton"   # the device's memory order (vfray.load's order=)

    def load(self):
        from .api import load

        return load(self.path, self.scalar, q=self.q, mode=self.mode, time_step=self.time_step, weld=self.weld,
                    nan_policy=self.nan_policy, cell_to_point=self.cell_to_point, order=self.order)

    def argv(self) -> list[str]:
        out = [os.fspath(self.path)]
        for flag, value in (("--q", self.q), ("--mode", self.mode), ("--scalar", self.scalar),
                            ("--time-step", self.time_step)):
            if value is not None:
                out += [flag, str(value)]
        if self.weld is not None:
            out += ["--weld", float_text(self.weld)]
        if self.nan_policy != "error":
            out += ["--nan-policy", self.nan_policy]
        if self.cell_to_point:
            out.append("--cell-to-point")
        if self.order != "morton":
            out += ["--mesh-order", self.order]
        return out


def camera_argv(camera: Camera) -> list[str]:
    """The flags that make CAMERA exactly: its eye, centre and up, size, and half-height or field of view."""
    if camera.is_band:
        raise UsageError("a band of a frame has no command line: give the whole frame's camera")
    out = []
    for flag, v in (("--eye", camera.eye), ("--center", camera.center), ("--up", camera.up)):
        out += [flag, *(float_text(x) for x in v)]
    out += ["--width", str(camera.width), "--height", str(camera.height)]
    out += ["--ortho", float_text(camera.ortho)] if camera.ortho is not None else ["--fov", float_text(camera.fov)]
    return out


def tf_json(tf) -> str:
    """TF (a TransferFunction) as the inline JSON `--tf` takes: the tables as they are, floats exact."""
    return json.dumps(tf.to_dict(), separators=(",", ":"))


def command_line(source: MeshSource, camera: Camera, tf, options: RenderOptions | None = None, *,
                 output: str = "out.exr", preview: str | None = None, device: str | None = None) -> list[str]:
    """The `vfray render` arguments (after `vfray`) that render this scene to OUTPUT (and PREVIEW) bitwise as
    the library does: SOURCE's mesh through CAMERA with TF (a TransferFunction: the default's tables are
    written out, so the line does not depend on the default) and OPTIONS."""
    options = options or RenderOptions()
    out = ["render", *source.argv(), *camera_argv(camera), "--tf", tf_json(tf), *options.argv(), "-o", str(output)]
    if preview:
        out += ["--png", str(preview)]
    if device:
        out += ["--device", device]
    return out


def command_text(argv: list[str]) -> str:
    """ARGV as one line a POSIX shell runs: `vfray` and the arguments, quoted."""
    return shlex.join(["vfray", *argv])
