"""``skillmotion bench``: the CHOREO paper's experiments on this project's stack, one command each."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from skillmotion_bench import driver, speed_options
from skillmotion_bench.tasks import MANIFEST

EXPERIMENTS = ("long-horizon", "ablation", "trackers", "sources", "ungated", "library", "speed", "stale", "scale",
               "all")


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
                    "experiment but library and speed; speed: runner, composer and gate speed as one JSON object "
                    "(--quick for a small run); stale: the committed reports the current checkout would not reproduce "
                    "(made under another lock, other versions or CPU, or on another library than --library or the "
                    "benchmark library under --out). Episodes "
                    "run in parallel through the shared executor, are recorded as JSON lines and resume when rerun.")
    p.add_argument("experiment", choices=EXPERIMENTS)
    p.add_argument("--out", type=Path, default=Path("bench/out"), help="work folder: library, records, failure "
                   "recordings (default bench/out)")
    p.add_argument("--results", type=Path, default=driver.RESULTS, help="where reports go (default bench/results)")
    p.add_argument("--motions", type=Path, default=driver.DEFAULT_MOTIONS)
    p.add_argument("--manifest", type=Path, default=MANIFEST)
    p.add_argument("--tracker", default="twist2",
                   help="long-horizon: the tracker, or several separated by commas, each reported in its own table "
                   "on the same tasks (e.g. twist2,holosoma-wbt-ppo with --lengths 2,3: the WBT arm; default twist2)")
    p.add_argument("--methods", metavar="LIST",
                   help="long-horizon: the rows to run, separated by commas: direct, hermite, stand-bridge, "
                   "motion-matching, choreo (choosing transitions by risk under the --perturb profile), "
                   "choreo-nominal (CHOREO composing for nominal conditions: the paper's seams and bridges), "
                   "and the arms routing (CHOREO routing skills between twist2, "
                   "holosoma-wbt-ppo and holosoma-loco by evidence) and recovery (CHOREO with fall prediction, the "
                   "tracker settling to a stand, and replanning); default the five methods. ungated: the executed rows "
                   "to run, of direct, choreo and choreo+verify (default all three)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--library", type=Path, help="use this library instead of building the benchmark library")
    p.add_argument("--limit", type=int, default=0, help="at most this many tasks per length (a reduced run)")
    p.add_argument("--lengths", help="only tasks of these plan lengths, e.g. 2,3 (a reduced run); with --extended "
                   "N also N seeded tasks per length, any length (16,32: plans longer than the manifest's)")
    p.add_argument("--subset", type=int, default=30, help="trajectories for the trackers and sources tables "
                   "(default 30)")
    p.add_argument("--extended", type=int, default=0, metavar="N",
                   help="N further seeded tasks per length, for comparisons between methods")
    p.add_argument("--assets", type=_assets_arg, default="default", metavar="default|fixed|N",
                   help="default: each method chooses its assets; fixed: each task's assets drawn once (seeded) "
                   "and recorded in a version-2 manifest beside the plan, every method composing those same "
                   "assets (CHOREO still chooses exits and entries within them); reports get a _fixed suffix; "
                   "scale: N, the library's size (e.g. 500, 3000, 30000, 100000)")
    p.add_argument("--perturb", default="nominal", metavar="PROFILE",
                   help="long-horizon and ungated: the runner's perturbation profile for every episode, drawn per (task, seed) "
                   "and the same for every method: nominal, latency (one control step of action delay), push "
                   "(60-120 N pelvis pushes for 0.1 s every 2-4 s), noise (observed joints 0.01 rad, 0.1 rad/s), "
                   "dynamics (friction 0.5-1.2, link masses and motor strength +-10 %%), sim2real (all of them); "
                   "reports get a _PROFILE suffix (default nominal)")
    p.add_argument("--seeds", type=int, default=None, metavar="K",
                   help="long-horizon and ungated: run each (task, method, tracker) K times, trial seeds --seed .. --seed+K-1, "
                   "each with 0.02 rad initial joint noise and its own perturbation draw; per-task success fractions "
                   "are compared by sign and Wilcoxon signed-rank tests (default 1, or 3 with --budget small)")
    p.add_argument("--trial-noise", type=float, default=None, metavar="RAD",
                   help="long-horizon and ungated: the initial joint noise of every trial (default 0.02 rad with --seeds above "
                   "1, else none); '--seeds 1 --seed 3 --trial-noise 0.02' runs trial seed 3 of a '--seeds 3 --seed 3' "
                   "run alone (the same episodes and record keys)")
    p.add_argument("--budget", choices=("full", "small"), default="full",
                   help="long-horizon: small is a reduced run (3 tasks per manifest length, 3 seeds unless given: "
                   "under 15 minutes on 2 cores once the library is built); reports get a _small suffix")
    p.add_argument("--manifest-v2", type=Path, help="the fixed-asset manifest (default "
                   "bench/long_horizon_manifest_v2.json)")
    p.add_argument("--scale", choices=("paper", "small"), default="paper",
                   help="library: paper (>= 3,000 admitted assets, the CHOREO paper's scale) or small (~100 assets, "
                   "a measurement); built under OUT/library_SCALE (default paper)")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask distributed scheduler")
    p.add_argument("--json", action="store_true")
    speed_options.register(p)
    p.set_defaults(func=run)


def _assets_arg(text: str) -> str | int:
    """--assets: default, fixed, or a positive number of assets (scale)."""
    if text in ("default", "fixed"):
        return text
    try:
        n = int(text.replace(",", "").replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give default, fixed or a number of assets") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: give at least 1 asset")
    return n


def run(args: argparse.Namespace) -> int:
    if args.experiment == "scale":
        from skillmotion_bench import scale

        if not isinstance(args.assets, int):
            raise SystemExit("skillmotion bench scale: give the library's size with --assets N (e.g. --assets 3000)")
        measured = scale.run_scale(args.assets, out=Path(args.out), motions=Path(args.motions))
        print(json.dumps(measured) if args.json else scale.summary(measured))
        return 0
    if args.experiment == "speed":
        from skillmotion_bench import provenance, speed

        measured = {**speed.run(args), **provenance.report_stamp(None)}
        print(json.dumps(measured, default=str) if args.json else speed.summary(measured))
        return 0
    if args.experiment == "stale":
        return _stale(args)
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


def _stale(args: argparse.Namespace) -> int:
    """List the reports under --results made elsewhere; exit 0 either way (a listing, not a check)."""
    from skillmotion_bench import provenance

    lib = Path(args.library) if args.library else Path(args.out) / "library.skm-lib"
    stale = provenance.stale_reports(Path(args.results), lib if lib.exists() else None)
    if args.json:
        print(json.dumps({"results": str(args.results), "library": str(lib) if lib.exists() else None,
                          "stale": [s.to_dict() for s in stale]}, indent=1))
        return 0
    if not lib.exists():
        print(f"no library at {lib}: the library hashes are not compared (build it, or pass --library)")
    for s in stale:
        print(f"{s.report}: " + "; ".join(s.reasons))
    print(f"{len(stale)} stale report(s) under {args.results}")
    return 0
