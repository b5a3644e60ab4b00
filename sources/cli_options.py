"""The command-line options every source command shares: the admission gate, workers and the report."""

from __future__ import annotations

import argparse
from pathlib import Path

from skillmotion_io.cli import args as args_


def add_ingest_options(p: argparse.ArgumentParser, *, report_name: str, workers_help: str) -> None:
    """``--check-tracking``, ``--workers``, ``--report`` (default ``LIBRARY/report_name``) and ``--json``."""
    p.add_argument("--check-tracking", nargs="?", const="twist2", default=None, metavar="TRACKER[,TRACKER...]",
                   help="admission also executes every asset with each TRACKER (default twist2) and leaves it into "
                        "standing, as 'skillmotion convert --check-tracking' does (about 1 s per asset and tracker)")
    p.add_argument("--workers", type=args_.WORKERS, default=1, help=workers_help)
    p.add_argument("--report", type=Path, help=f"write the JSON report here (default: LIBRARY/{report_name})")
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
