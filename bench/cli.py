"""``skillmotion bench``: the CHOREO paper's experiments on this project's stack, one command each."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from skillmotion_bench import driver
from skillmotion_bench.tasks import MANIFEST

EXPERIMENTS = ("long-horizon", "ablation", "trackers", "sources", "ungated", "library", "all")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench", help="run the paper's experiments end to end and write reports",
        description="long-horizon: 130 fixed tasks x 5 methods (paper Table 1); ablation: CHOREO without each of "
                    "its parts (Table 4); trackers: the same 30 admitted trajectories through every tracker "
                    "(Table 3); sources: import and execution by source kind (Table 2); ungated: 200 seeded five-action "
                    "plans on a library converted with --segment and no physical check, every method composed, "
                    "direct and CHOREO executed; library: build the benchmark library at --scale (paper: at least 3,000 "
                    "admitted assets from the motion clips, LOCO rollouts of the fixed set and the wide plan, and "
                    "generative samples, all through the TWIST2 gate; resumable; use it with --library); all: every "
                    "experiment but library. Episodes "
                    "run in parallel through the shared executor, are recorded as JSON lines and resume when rerun.")
    p.add_argument("experiment", choices=EXPERIMENTS)
    p.add_argument("--out", type=Path, default=Path("bench/out"), help="work folder: library, records, failure "
                   "recordings (default bench/out)")
    p.add_argument("--results", type=Path, default=driver.RESULTS, help="where reports go (default bench/results)")
    p.add_argument("--motions", type=Path, default=driver.DEFAULT_MOTIONS)
    p.add_argument("--manifest", type=Path, default=MANIFEST)
    p.add_argument("--tracker", default="twist2")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--library", type=Path, help="use this library instead of building the benchmark library")
    p.add_argument("--limit", type=int, default=0, help="at most this many tasks per length (a reduced run)")
    p.add_argument("--lengths", help="only tasks of these plan lengths, e.g. 2,3 (a reduced run)")
    p.add_argument("--subset", type=int, default=30, help="trajectories for the trackers and sources tables "
                   "(default 30)")
    p.add_argument("--extended", type=int, default=0, metavar="N",
                   help="N further seeded tasks per length, for comparisons between methods")
    p.add_argument("--assets", choices=("default", "fixed"), default="default",
                   help="default: each method chooses its assets; fixed: each task's assets drawn once (seeded) "
                   "and recorded in a version-2 manifest beside the plan, every method composing those same "
                   "assets (CHOREO still chooses exits and entries within them); reports get a _fixed suffix")
    p.add_argument("--manifest-v2", type=Path, help="the fixed-asset manifest (default "
                   "bench/long_horizon_manifest_v2.json)")
    p.add_argument("--scale", choices=("paper", "small"), default="paper",
                   help="library: paper (>= 3,000 admitted assets, the CHOREO paper's scale) or small (~100 assets, "
                   "a measurement); built under OUT/library_SCALE (default paper)")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask distributed scheduler")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    results = {}
    for exp in (("long-horizon", "ablation", "trackers", "sources", "ungated") if args.experiment == "all"
                else (args.experiment,)):
        if exp == "long-horizon":
            results[exp] = driver.long_horizon(args)
        elif exp == "ablation":
            results[exp] = driver.long_horizon(args, ablation=True)
        elif exp == "trackers":
            results[exp] = driver.trackers(args)
        elif exp == "library":
            from skillmotion_bench import library_build

            results[exp] = library_build.run(args)
        elif exp == "ungated":
            from skillmotion_bench import ungated

            results[exp] = ungated.run(args)
        else:
            results[exp] = driver.sources(args)
        if not args.json:
            print(Path(results[exp]["report"]).read_text())
    if args.json:
        print(json.dumps(results, indent=1, default=str))
    return 0
