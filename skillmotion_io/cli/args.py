"""The argparse types every command's numeric options use: finite, in range, and 0 only where it means something.

One place decides what a count, a seed, a duration, a rate, a threshold or a number of workers may be,
so that ``nan``, ``inf``, ``-1`` and ``0`` are refused (or accepted) alike across commands, with an
argparse usage error (exit 2) that names the option and the range. Each type is a callable object
with a ``describe`` text that ``--help`` lines and the CLI fuzz tests read.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

MAX_WORKERS = 512
MAX_SEED = 2**32 - 1  # numpy's SeedSequence-free generators take 32-bit seeds
MAX_SECONDS = 3600.0  # an hour of motion at 30 Hz is 108,000 frames: far above any skill, well below memory
MIN_RATE_HZ, MAX_RATE_HZ = 1.0, 1000.0  # the plausible range of frame rates (SPEC.md's SKM306)


@dataclass(frozen=True)
class IntRange:
    """An integer in [low, high]."""

    what: str
    low: int | None = None
    high: int | None = None

    def __call__(self, text: str) -> int:
        try:
            value = int(text.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number ({self.describe})") from None
        if (self.low is not None and value < self.low) or (self.high is not None and value > self.high):
            raise argparse.ArgumentTypeError(f"{text} is out of range: {self.describe}")
        return value

    @property
    def describe(self) -> str:
        if self.high is None:
            return f"{self.what}, at least {self.low}" if self.low is not None else self.what
        return f"{self.what}, from {self.low} to {self.high}"

    @property
    def __name__(self) -> str:  # argparse names the type in some messages
        return self.what


@dataclass(frozen=True)
class FloatRange:
    """A finite number in [low, high]; ``low_open`` excludes ``low`` itself (a positive duration or rate)."""

    what: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False

    def __call__(self, text: str) -> float:
        try:
            value = float(text.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number ({self.describe})") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number ({self.describe})")
        below = self.low is not None and (value <= self.low if self.low_open else value < self.low)
        if below or (self.high is not None and value > self.high):
            raise argparse.ArgumentTypeError(f"{text} is out of range: {self.describe}")
        return value

    @property
    def describe(self) -> str:
        if self.low is None and self.high is None:
            return f"{self.what}, finite"
        lo = "above" if self.low_open else "at least"
        if self.high is None:
            return f"{self.what}, {lo} {self.low:g}"
        if self.low is None:
            return f"{self.what}, at most {self.high:g}"
        return f"{self.what}, {lo} {self.low:g} and at most {self.high:g}"

    @property
    def __name__(self) -> str:
        return self.what


COUNT = IntRange("a count", low=1)
COUNT_OR_ZERO = IntRange("a count (0: none)", low=0)
SEED = IntRange("a seed", low=0, high=MAX_SEED)
WORKERS = IntRange("a number of worker processes", low=1, high=MAX_WORKERS)
PORT = IntRange("a TCP port (0: any free port)", low=0, high=65535)
SECONDS = FloatRange("a duration in seconds", low=0.0, high=MAX_SECONDS, low_open=True)
RATE = FloatRange("a frame rate in Hz", low=MIN_RATE_HZ, high=MAX_RATE_HZ)
THRESHOLD = FloatRange("a threshold", low=0.0)
NON_NEGATIVE = FloatRange("a non-negative number", low=0.0)
FINITE = FloatRange("a number")
ANGLE_STD = FloatRange("a standard deviation in radians", low=0.0, high=math.pi)


def frame_index(text: str) -> int:
    """A frame number: any whole number (negative counts from the end; the command checks the range)."""
    try:
        return int(text.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number (a frame index)") from None


NUMERIC_TYPES = (IntRange, FloatRange)
