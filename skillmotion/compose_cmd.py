"""``skillmotion compose``: the composer's command, plus ``--run`` to execute the result.

The composer defines the options and the composition step (:mod:`skillmotion_composer.cli`); executing
the composed reference needs the runner, which the composer never imports, so the command is
registered here, where both meet: ``--run`` hands the asset as written to
:func:`skillmotion.pipeline.run_reference`. With ``--json`` the output is one document, the
composition's, with the run's episode record under ``run``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from skillmotion_composer import cli as composer_cli
from skillmotion_io.cli import args as args_
from skillmotion_io.cli.common import EXIT_INVALID, EXIT_OK, print_json
from skillmotion_io.core.errors import UsageError
from skillmotion_io.model import SkillAsset


def register(sub: argparse._SubParsersAction) -> None:
    p = composer_cli.register(sub)
    p.add_argument("--run", action="store_true", help="execute the result in MuJoCo with --tracker, as "
                   "'skillmotion run' does (its logs go to --rrd and --mcap, or under runs/)")
    p.add_argument("--conditions", type=conditions_name, default="nominal", metavar="nominal|PROFILE",
                   help="what execution will meet, for CHOREO's choice of transition by estimated risk: nominal "
                   "(default: the CHOREO paper's seams and bridges, which nothing separates from the other kinds "
                   "nominally) or one of the runner's perturbation profiles (latency, push, noise, dynamics, "
                   "sim2real: short blends, cuts and seams where long synthetic motion is the risk; assets whose "
                   "robustness evidence for PROFILE shows falls, from 'library check-tracking --conditions "
                   "PROFILE', cost more); recorded in the composition")
    p.add_argument("--verify-draws", type=args_.COUNT_OR_ZERO, default=0, metavar="K",
                   help="with --conditions PROFILE: execute the 3 least risky transitions of each boundary's chosen "
                   "exit and entry under K draws of PROFILE in MuJoCo (one batch; about 6 s per boundary with K = 4 "
                   "on 2 cores) and keep the one surviving most; its risk becomes the share of draws it fell in")
    p.add_argument("--rrd", type=Path, help="Rerun recording of the --run execution")
    p.add_argument("--mcap", type=Path, help="MCAP log of the --run execution")
    p.add_argument("--plans", type=Path, metavar="FILE",
                   help="compose every plan of FILE from the library opened once (JSON: a list of instructions or "
                   "of {\"instruction\": ...} / {\"plan\": [labels]} objects, each with an optional \"name\"; "
                   "or one instruction a line); --json prints one document, a plan that fails is reported in its "
                   "place; -o LIB adds every composition to a library")
    p.add_argument("--force", action="store_true", help="replace an existing --output file or folder (and --rrd, "
                   "--mcap); without it an existing one is refused (a library output is added to, never replaced)")
    p.set_defaults(func=run)


def check_arguments(args: argparse.Namespace) -> None:
    """What ``compose`` is asked to do is possible and its outputs are safe to write, before any composing."""
    from skillmotion_io.cli.common import no_input
    from skillmotion_io.cli.outputs import check_output
    from skillmotion_io.library.store import LIBRARY_SUFFIX, is_library

    if args.plan and (args.instruction or "").strip():
        raise UsageError("give an instruction or --plan, not both (the plan would silently replace the "
                         "instruction)", field="plan")
    check_trackers((args.tracker, *composer_cli.tracker_names(args.trackers)))
    if not args.library.exists():
        raise no_input(args.library, "no such library")
    written: list[Path] = []
    if args.output is not None:
        if is_library(args.output) or args.output.name.endswith(LIBRARY_SUFFIX):
            same = args.output.exists() and args.output.resolve() == args.library.resolve()
            check_output(args.output, kind="library", inputs=() if same else [args.library])
        else:
            kind = "folder" if args.output.name.endswith(".skm.zarr") else "file"
            check_output(args.output, kind=kind, force=args.force, inputs=[args.library])
        written.append(args.output)
    for option, path in (("--rrd", args.rrd), ("--mcap", args.mcap)):
        if path is not None:
            if not args.run:
                raise UsageError(f"{option} names the log of --run: add --run", field=option)
            check_output(path, force=args.force, option=option, inputs=[args.library], others=written)
            written.append(path)


def conditions_name(text: str) -> str:
    """``--conditions``: nominal or a perturbation profile the runner knows."""
    from skillmotion_runner.perturb import PROFILES

    if text not in PROFILES:
        raise argparse.ArgumentTypeError(f"unknown conditions {text!r} (choose from {', '.join(PROFILES)})")
    return text


def check_trackers(names: tuple[str, ...]) -> None:
    """Every ``--trackers`` name is one the runner knows (before any composing)."""
    from skillmotion_runner.trackers import TRACKERS, is_spec_file

    unknown = [n for n in names if n not in TRACKERS and not is_spec_file(n)]
    if unknown:
        raise UsageError(f"--trackers: unknown tracker {unknown[0]!r}; known: {', '.join(TRACKERS)}",
                         field="trackers")


def run_tracker(asset: SkillAsset, default: str) -> str:
    """The tracker ``--run`` is given: the one the segment table runs it with (``skillmotion_runner.jobs.table_tracker``;
    segments naming none run ``default``), else ``default``. A
    composition routed between several trackers runs routed (``skillmotion_runner.routed``: each segment by the
    tracker it names, handed over inside transitions; segments naming none by ``default``)."""
    from skillmotion_runner.jobs import table_tracker

    return table_tracker(asset, default) or default


def run(args: argparse.Namespace) -> int:
    if args.plans is not None:
        from skillmotion import compose_plans
        from skillmotion_io.cli.common import no_input
        from skillmotion_io.cli.outputs import check_output

        compose_plans.check_arguments(args)
        check_trackers((args.tracker, *composer_cli.tracker_names(args.trackers)))
        if not args.library.exists():
            raise no_input(args.library, "no such library")
        if args.output is not None:
            same = args.output.exists() and args.output.resolve() == args.library.resolve()
            check_output(args.output, kind="library", inputs=() if same else [args.library])
        return compose_plans.run(args)
    from skillmotion.pipeline import run_reference

    check_arguments(args)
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
        from skillmotion_runner.cli import print_single

        print_single(record)
    return EXIT_INVALID if record.get("error") else EXIT_OK
