"""The argument parser of every vfray command: a usage error is one line (UsageError), never argparse's exit."""

from __future__ import annotations

import argparse
import re

from ..errors import UsageError

# A negative number in any notation Python writes (-2e-05, -1.5E+300): argparse's own pattern takes only
# -12 and -1.5, so `--eye 1 -2e-05 3` would read -2e-05 as a flag.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


class Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message):  # one line, exit status 2
        raise UsageError(message, self.prog)


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (the parser judges it: a usage error, exit status 2)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, not {n}")
    return n


def float_list(text: str) -> tuple:
    """argparse type: comma-separated finite numbers, e.g. 0.5,1.25."""
    try:
        out = tuple(float(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None
    if not all(abs(x) < float("inf") for x in out):
        raise argparse.ArgumentTypeError(f"must be finite numbers, not {text}")
    return out


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (x > 0 and x < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number, not {text}")
    return x
