"""What every source command shares on the command line: the admission gate, workers and report options, and
the end of the command (progress bar, report file, summary or JSON, exit code)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from skillmotion_io.cli import args as args_


def add_ingest_options(p: argparse.ArgumentParser, *, report_name: str, workers_help: str) -> None:
    """``--check-tracking``, ``--workers``, ``--report`` (default ``LIBRARY/report_name``) and ``--json``."""
    p.add_argument("--check-tracking", nargs="?", const="twist2", default=None, metavar="TRACKER[,TRACKER...]",
                   help="admission also executes every asset with each TRACKER (default twist2) and leaves it into "
                        "standing, as 'skillmotion convert --check-tracking' does (about 1 s per asset and tracker)")
    p.add_argument("--workers", type=args_.WORKERS, default=1, help=workers_help)
    p.add_argument("--report", type=Path, help=f"write the JSON report here (default: LIBRARY/{report_name})")
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    p.set_defaults(report_name=report_name)


def finish_command(run: Callable[[Callable[[Any], None]], Any], total: int, args: argparse.Namespace, *, desc: str,
                   unit: str, summary: Callable[[dict[str, Any]], None]) -> int:
    """The end of a source command: ``run(on_done)`` under a progress bar, the report written atomically to
    ``--report`` (default: beside the library), one JSON document (``--json``) or the summary printed, and
    the exit code."""
    import json
    import sys

    from tqdm import tqdm

    from skillmotion_io.atomic import write_bytes_atomic
    from skillmotion_io.cli.common import EXIT_INVALID, EXIT_OK, interactive, print_json

    bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=not interactive())
    try:
        report = run(lambda _: bar.update(1))
    finally:
        bar.close()
    doc = report.to_dict()
    write_bytes_atomic(args.report or args.library / args.report_name, json.dumps(doc, indent=2).encode())
    if args.json:
        print_json(doc)
    else:
        summary(doc)
    return EXIT_INVALID if doc["failed"] else EXIT_OK
