"""The ``skillmotion bench speed`` options: light to import, since every ``skillmotion`` invocation builds its
parser; the measurements themselves (``skillmotion_bench.speed``) import the runner and the viewer's logging."""

from __future__ import annotations

import argparse

from skillmotion_io.cli import args as args_

PARTS = ("runner", "compose", "gate")


def register(p: argparse.ArgumentParser) -> None:
    """The ``bench speed`` options (added to the bench command's parser)."""
    g = p.add_argument_group("speed")
    g.add_argument("--quick", action="store_true", help="speed: a small run (4 s of the walk, one repeat, "
                   "one gate file, compose with one repeat)")
    g.add_argument("--repeats", type=args_.COUNT, default=3, help="speed: timed runs per configuration, best counts")
    g.add_argument("--gate-files", type=args_.COUNT, default=3, metavar="N",
                   help="speed: motion files sampled for the gate (each segmented into 3-8 s pieces; default 3)")
    g.add_argument("--parts", default=",".join(PARTS), help="speed: which of runner,compose,gate to measure")
