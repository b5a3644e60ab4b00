"""``skillmotion compose``: the composer's command, plus ``--run`` to execute the result.

The composer defines the options and the composition step (:mod:`composer.cli`); executing
the composed reference needs the runner, which the composer never imports, so the command is
registered here, where both meet: ``--run`` hands the asset as written to
:func:`skillmotion.pipeline.run_reference`. With ``--json`` the output is one document, the
composition's, with the run's episode record under ``run``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from composer import cli as composer_cli
from skillmotion_io.cli.common import EXIT_INVALID, EXIT_OK, print_json
from skillmotion_io.errors import UsageError
from skillmotion_io.model import SkillAsset


def register(sub: argparse._SubParsersAction) -> None:
    p = composer_cli.register(sub)
    p.add_argument("--run", action="store_true", help="execute the result in MuJoCo with --tracker, as "
                   "'skillmotion run' does (its logs go to --rrd and --mcap, or under runs/)")
    p.add_argument("--rrd", type=Path, help="Rerun recording of the --run execution")
    p.add_argument("--mcap", type=Path, help="MCAP log of the --run execution")
    p.set_defaults(func=run)


def check_trackers(names: tuple[str, ...]) -> None:
    """Every ``--trackers`` name is one the runner knows (before any composing)."""
    from runner.trackers import TRACKERS, is_spec_file

    unknown = [n for n in names if n not in TRACKERS and not is_spec_file(n)]
    if unknown:
        raise UsageError(f"--trackers: unknown tracker {unknown[0]!r}; known: {', '.join(TRACKERS)}",
                         field="trackers")


def run_tracker(asset: SkillAsset, default: str) -> str:
    """The tracker ``--run`` is given: the one the segment table runs it with (``runner.jobs.table_tracker``;
    segments naming none run ``default``), else ``default``. A
    composition routed between several trackers runs routed (``runner.supervise``: each segment by the
    tracker it names, handed over inside transitions; segments naming none by ``default``)."""
    from runner.jobs import table_tracker

    return table_tracker(asset, default) or default


def run(args: argparse.Namespace) -> int:
    from skillmotion.pipeline import run_reference

    check_trackers(composer_cli.tracker_names(args.trackers))
    outcome = composer_cli.compose_from_args(args)
    if not args.run:
        if args.json:
            print_json(composer_cli.outcome_dict(outcome))
        else:
            composer_cli.print_outcome(outcome)
        return composer_cli.exit_code(outcome)
    if not args.json:
        composer_cli.print_outcome(outcome)
        sys.stdout.flush()  # the composition's summary before the episode's (which takes a while)
    record = run_reference(outcome.written, run_tracker(outcome.written, args.tracker), rrd=args.rrd, mcap=args.mcap)
    if args.json:
        print_json({**composer_cli.outcome_dict(outcome), "run": record})
    else:
        from runner.cli import print_single

        print_single(record)
    return EXIT_INVALID if record.get("error") else EXIT_OK
