"""Checks of the numeric command-line flags of the scripts: a value that makes no sense (nan, inf, or
out of its range) is refused by argparse in one line, before any work is done; and fail(), the one
line a script ends with when it refuses its input.
"""

import argparse
import math
import sys

from .spec import MAX_SPEED_MPS

# (test, what a value must be); nan fails every comparison, so each test also refuses it
POSITIVE = (lambda v: 0 < v < math.inf, "positive and finite")
NON_NEGATIVE = (lambda v: 0 <= v < math.inf, ">= 0 and finite")
FINITE = (math.isfinite, "finite")


def at_least(low: int):
    return (lambda v: v >= low, f">= {low}")


def between(low: float, high: float, open_high: bool = False):
    if open_high:
        return (lambda v: low <= v < high, f"in [{low:g}, {high:g})")
    return (lambda v: low <= v <= high, f"in [{low:g}, {high:g}]")


SPEED = (lambda v: 0 < v <= MAX_SPEED_MPS, f"in (0, {MAX_SPEED_MPS:g}] m/s")  # --speed, up to the Jackal's top speed

class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (the usage is a --help away)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def check(parser: argparse.ArgumentParser, args, rules: dict) -> None:
    """parser.error on the first flag whose value fails its rule; None means not given."""
    for dest, (ok, what) in rules.items():
        value = getattr(args, dest)
        if value is not None and not ok(value):
            parser.error(f"--{dest.replace('_', '-')} must be {what}, not {value}")


def fail(error: Exception | str, status: int = 2) -> int:
    """A script refused its input (a dataset, a checkpoint, a value): `error: ...` on stderr, one line.
    Returns the exit status for main() to return."""
    print(f"error: {error}", file=sys.stderr)
    return status
