"""The command line: `vfray render`, `vfray orbit`, `vfray devices`, `vfray info`, `vfray surface`, `vfray
compare`. commands.py runs them over the library (vfray.api), grammar.py holds every parser and flag (the
render options' flags come from vfray.options), args.py the parser class and argument types."""

from .commands import main
from .grammar import VIEW_NAMES, add_scene_arguments, add_scheduler_arguments, build_parser

__all__ = ["VIEW_NAMES", "add_scene_arguments", "add_scheduler_arguments", "build_parser", "main"]
