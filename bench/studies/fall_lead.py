"""How early can the fall predictor warn, at what false-alarm cost? Its signs recorded on a run's own episodes.

    python bench/studies/fall_lead.py --records bench/out/long_horizon_sim2real_x3/records.jsonl --falls 22 --completed 120

Replays plain CHOREO episodes of a ``bench long-horizon`` records file (every fall or the first
``--falls``, and the first ``--completed`` completed ones) with the predictor's signs recorded each control step
(``fall_calibration.plain_run``), then judges the recordings again under the default
thresholds scaled by each ``--scales`` factor (``fall_calibration.scaled``: smaller warns
earlier). Per factor: the falls warned at least ``--lead`` seconds before their fall condition
began (the fall time a record gives; the persistent rule declares the fall 0.5 s later): the lead
the caught sim2real falls had (``skillmotion_runner.recovery.controllers.settle``); the falls warned at all; and
the completed episodes warned (false alarms). Recovery can only save the first kind and pays for
every false alarm, so this is the frontier any threshold choice of these signs sits on.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from tqdm import tqdm

from skillmotion_io.atomic import atomic_file
from skillmotion_io.executor import make_executor, map_unordered


def onset(series: list[dict[str, float]]) -> int:
    """The step at which the fall condition began that the recording ends in (its last unbroken run)."""
    k = len(series) - 1
    while k > 0 and series[k - 1].get("condition", 0.0):
        k -= 1
    return k


def frontier(runs: list[dict[str, Any]], factors: list[float], lead_s: float, dt: float = 0.02) -> list[dict[str, Any]]:
    """Per threshold factor: falls warned ``lead_s`` early, falls warned, completed runs warned."""
    from fall_calibration import scaled

    from skillmotion_runner.recovery.config import DEFAULT_PREDICTOR
    from skillmotion_runner.recovery.predict import first_warning

    falls = [r for r in runs if not r["completed"]]
    done = [r for r in runs if r["completed"]]
    out = []
    for f in factors:
        cfg = scaled(DEFAULT_PREDICTOR, f)
        leads = []
        for r in falls:
            k = first_warning(r["series"], cfg)
            leads.append(None if k is None else (onset(r["series"]) - k) * dt)
        out.append({"factor": f, "falls": len(falls), "warned_early": sum(1 for x in leads if x is not None
                                                                          and x >= lead_s - 1e-9),
                    "warned": sum(1 for x in leads if x is not None), "completed": len(done),
                    "false_alarms": sum(1 for r in done if first_warning(r["series"], cfg) is not None),
                    "leads_s": [None if x is None else round(x, 2) for x in leads]})
    return out


def _replay(job: tuple[dict[str, Any], str]) -> dict[str, Any]:
    """One case of ``recovery_trial.cases`` replayed with the signs recorded: an executor's job."""
    from fall_calibration import plain_run

    c, library = job
    return plain_run({"id": c["task_id"], "plan": c["plan"]}, library, c["perturb"], c["seed"])


def main(argv: list[str] | None = None) -> int:
    from recovery_trial import cases

    ap = argparse.ArgumentParser(prog="python bench/studies/fall_lead.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--records", type=Path, help="a bench long-horizon records.jsonl (not needed with --load)")
    ap.add_argument("--library", default="bench/out/library.skm-lib", help="the library the run composed from")
    ap.add_argument("--falls", type=int, default=None,
                    help="falls to replay, the file's first (default: every one)")
    ap.add_argument("--tasks", default="*", metavar="GLOB",
                    help="only tasks whose id matches, e.g. 'lh-*' for the manifest's (default: every task)")
    ap.add_argument("--completed", type=int, default=120, help="completed episodes to replay (default 120)")
    ap.add_argument("--scales", default="0.5,0.6,0.7,0.8,0.9,1", help="threshold factors (default 0.5 ... 1)")
    ap.add_argument("--lead", type=float, default=0.5,
                    help="the lead (s) before the fall condition that counts as early (default 0.5)")
    ap.add_argument("--save", type=Path, help="write the recorded runs here (JSON), to judge them again with --load")
    ap.add_argument("--load", type=Path, help="judge runs recorded by --save instead of replaying episodes")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: the shared executor's, one per core)")
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    args = ap.parse_args(argv)
    source = args.load or args.records
    if source is None or not source.is_file():
        ap.error(f"{'--load' if args.load else '--records'} {source}: no such file" if source else
                 "give --records (a records.jsonl to replay) or --load (runs saved by --save)")
    if args.load:
        try:
            runs = json.loads(args.load.read_text())
        except (ValueError, UnicodeDecodeError) as exc:
            ap.error(f"--load {args.load}: not JSON ({exc})")
    else:
        jobs = [(c, args.library) for c in cases(args.records, args.falls, args.completed, tasks=args.tasks)]
        with tqdm(total=len(jobs), desc="plain runs", unit="episode", file=sys.stderr, disable=args.json) as bar, \
                make_executor(args.workers) as executor:
            runs = map_unordered(_replay, jobs, executor, on_done=lambda _: bar.update())
        runs = [r for r in runs if r.get("composed")]
    if args.save:
        with atomic_file(args.save) as tmp:  # a killed save never leaves half a file
            tmp.write_text(json.dumps(runs))
    try:
        rows = frontier(runs, [float(x) for x in args.scales.split(",")], args.lead)
    except (KeyError, TypeError, IndexError) as exc:
        if not args.load:
            raise  # replayed runs of the wrong shape are a bug here, not the user's input
        ap.error(f"--load {args.load}: not runs recorded by --save ({exc})")
    if args.json:
        print(json.dumps({"records": str(args.records), "lead_s": args.lead, "frontier": rows}))
        return 0
    print(f"| threshold factor | falls warned >= {args.lead:g} s before the fall condition | falls warned | "
          "completed runs warned |")
    print("|---|---|---|---|")
    for row in rows:
        print(f"| {row['factor']:g} | {row['warned_early']}/{row['falls']} | {row['warned']}/{row['falls']} | "
              f"{row['false_alarms']}/{row['completed']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
