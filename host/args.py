"""The argument parser of every vfray command: a usage error is one line (UsageError), never argparse's exit."""

from __future__ import annotations

import argparse

from .errors import UsageError


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit status 2
        raise UsageError(message, self.prog)
