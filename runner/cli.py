"""``skillmotion run``: execute assets on the simulated G1 with a tracker, logged to Rerun and MCAP."""

from __future__ import annotations

import argparse
import fnmatch
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from tqdm import tqdm

from skillmotion_io.cli import args as args_
from skillmotion_io.cli.common import (
    EXIT_INVALID,
    EXIT_OK,
    EXIT_USAGE,
    add_json_flag,
    error,
    interactive,
    no_input,
    print_json,
)
from skillmotion_io.core.errors import UsageError
from skillmotion_io.executor import batch_size_for, make_executor, map_batched
from skillmotion_runner.jobs import LOG_POLICIES, RunJob, run_jobs
from skillmotion_runner.logs.mesh_detail import DEFAULT_MESHES, MESH_DETAILS
from skillmotion_runner.perturb import PROFILES, perturbation_profile
from skillmotion_runner.recovery.config import CONTROLLERS as RECOVERY_CONTROLLERS
from skillmotion_runner.routing import RoutingError
from skillmotion_runner.trackers import TRACKERS, is_spec_file

RUNNABLE = ("admitted", "repaired")
DEFAULT_TRACKER = "twist2"
ROUTING_CODE = RoutingError.code  # a segment names a tracker that cannot be made


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run", help="execute assets in MuJoCo with a tracker and log every run",
        description="Execute SkillMotion assets on the Unitree G1 in MuJoCo through a tracking controller. "
                    "One asset: prints its episode summary and writes a Rerun .rrd and an MCAP log (by default "
                    "under runs/). A library without ids: runs every admitted asset (or those --select picks) "
                    "in parallel and prints a table per tracker. Records (and --json) come in input order, each input once per "
                    "tracker in --tracker order; each names its source (file, or library and id, and the content "
                    "checksum) and the versions that ran it. Trackers: "
                    + "; ".join(f"{k}: {v}" for k, v in TRACKERS.items()) + ".",
        epilog="Examples: skillmotion run demo_out/library --select 'twist2/*' --tracker twist2,pd  |  "
               "skillmotion run g1_moves/J_Dance2_Salsa.csv --library demo_out/library --rrd salsa.rrd")
    p.add_argument("assets", nargs="*", metavar="ASSET",
                   help="asset files, asset ids (with --library), or a library (runs all its admitted assets)")
    p.add_argument("--library", "-L", type=Path, metavar="LIB", help="the library that ASSET ids refer to")
    p.add_argument("--select", metavar="PATTERN", action="append", default=[],
                   help="in a library, run assets whose id matches this glob or whose label or alias equals it "
                        "(repeatable)")
    p.add_argument("--limit", type=args_.COUNT, help="run at most this many assets")
    p.add_argument("--tracker", "-t", default=None,
                   help="tracker name or a declarative tracker spec (.json, see runner/trackers/declarative.py), "
                        "or several separated by commas (default twist2); a composed asset whose segments name "
                        "a tracker runs with the one they name (SPEC.md section 5): this one runs the segments "
                        "that name none")
    p.add_argument("--policy", type=Path, help="policy file for the tracker (default: the asset manager's copy)")
    p.add_argument("--seed", type=args_.SEED, default=0, help="random seed (initial joint noise); same seed, same record")
    p.add_argument("--noise", type=args_.ANGLE_STD, default=0.0, metavar="RAD", help="std of initial joint noise (rad)")
    p.add_argument("--perturb", default="nominal", metavar="PROFILE",
                   help="perturbation profile, drawn per episode from --seed: "
                        + "; ".join(f"{k}: {v.description}" for k, v in PROFILES.items()).replace("%", "%%")
                        + " (default nominal)")
    p.add_argument("--recover", action="store_true",
                   help="watch every step for a predicted fall; on one, a recovery controller takes over until the "
                        "robot is stable (--recovery-controller); then the tracker resumes the reference, or the "
                        "rest of the plan is composed again from the measured state (from the asset's library, or "
                        "--library) and the episode goes on; the interrupted skill is retried once (skillmotion_runner.recovery)")
    p.add_argument("--recovery-controller", choices=RECOVERY_CONTROLLERS, default="tracker", metavar="CONTROLLER",
                   help="with --recover: 'tracker' (default) settles the tracker in control to a stand; 'loco' hands "
                        "the robot to holosoma LOCO; 'auto' chooses LOCO where the centre of mass drifts off faster "
                        "than 0.6 m/s beyond the reference, else settles")
    p.add_argument("--rrd", type=Path, help="write the Rerun recording here (single asset)")
    p.add_argument("--meshes", choices=MESH_DETAILS, default=DEFAULT_MESHES,
                   help="how the .rrd draws the robot and its reference ghost: full (the model's own meshes), "
                        "simplified (vertices merged on a 4 mm grid) or none (an ellipsoid per body: the "
                        f"smallest file); default {DEFAULT_MESHES}")
    p.add_argument("--mcap", type=Path, help="write the MCAP log here (single asset)")
    p.add_argument("--log-dir", "-o", type=Path, default=Path("runs"), help="where logs go by default (default runs/)")
    p.add_argument("--log", choices=LOG_POLICIES, default=None,
                   help="which runs keep their logs: all (default for one asset), failures (default for "
                        "batches), none")
    p.add_argument("--workers", type=args_.WORKERS, default=None, help="parallel worker processes (default: CPU count)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask distributed scheduler instead")
    p.add_argument("--force", action="store_true", help="replace existing --rrd and --mcap files")
    add_json_flag(p)
    p.set_defaults(func=run)


def _library_ids(library: Path, patterns: list[str], limit: int | None,
                 skipped: dict[str, list[str]] | None = None) -> list[str]:
    """The runnable (admitted or repaired) assets of ``library`` that ``patterns`` select.

    Selected assets left out for their status go into ``skipped`` (status -> ids), so that an
    empty selection can say why.
    """
    from skillmotion_io.library.store import Library

    with Library(library) as lib:
        ids = []
        for aid in lib.ids():
            entry = lib.entry(aid)
            sem = entry.metadata["semantic"]
            names = {sem.get("label"), *sem.get("aliases", [])}
            if patterns and not any(fnmatch.fnmatch(aid, pat) or pat in names for pat in patterns):
                continue
            if entry.status not in RUNNABLE:  # pending and quarantined assets are never executed in a batch
                if skipped is not None:
                    skipped.setdefault(entry.status, []).append(aid)
                continue
            ids.append(aid)
    return ids[:limit] if limit else ids


def _nothing_to_run(libraries: list[str], skipped: dict[str, list[str]], patterns: list[str]) -> UsageError:
    """The error for an empty run, saying which selected assets were left out and what to do."""
    where = libraries[0] if len(libraries) == 1 else None
    if not skipped:
        if libraries and patterns:
            return UsageError(f"nothing to run: no asset matches --select {' '.join(patterns)} (an id glob, a "
                              "label or an alias)", path=where)
        if libraries:
            return UsageError("nothing to run: the library holds no assets", path=where)
        return UsageError("nothing to run: name asset files, ids with --library, or a library")
    parts = []
    for status, ids in sorted(skipped.items()):
        shown = ", ".join(ids[:3]) + (f" and {len(ids) - 3} more" if len(ids) > 3 else "")
        parts.append(f"{len(ids)} {status} ({shown})")
    first = next(iter(sorted(skipped.items())))[1][0]
    hints = []
    if "pending" in skipped:
        hints.append("pending assets have not been through the admission gate; composing a reference into the "
                     "library (again) admits it when it validates")
    if "quarantined" in skipped:
        hints.append(f"skillmotion library show {where or 'LIB'} ID prints why an asset was quarantined")
    hints.append(f"to run one anyway, name it: skillmotion run '{first}' --library {where or 'LIB'}")
    return UsageError("nothing to run: a library run executes only admitted and repaired assets, and the "
                      f"selected ones are {', '.join(parts)}; " + "; ".join(hints), path=where)


def _jobs(args: argparse.Namespace) -> list[RunJob]:
    from skillmotion_io.library.store import is_library

    trackers = [t.strip() for t in (args.tracker or DEFAULT_TRACKER).split(",") if t.strip()]
    unknown = [t for t in trackers if t not in TRACKERS and not is_spec_file(t)]
    if unknown:
        raise UsageError(f"unknown tracker {unknown[0]!r}; known: {', '.join(TRACKERS)}", field="tracker")
    perturbation_profile(args.perturb)  # an unknown profile is a usage error naming the profiles
    if args.policy is not None:
        _check_policy(args.policy, trackers)
    targets: list[tuple[str, str | None]] = []
    libraries: list[str] = []
    skipped: dict[str, list[str]] = {}
    if not args.assets and args.library:
        libraries.append(str(args.library))
        targets = [(i, str(args.library)) for i in _library_ids(args.library, args.select, args.limit, skipped)]
    for spec in args.assets:
        if is_library(spec):
            libraries.append(spec)
            targets += [(i, spec) for i in _library_ids(Path(spec), args.select, args.limit, skipped)]
        elif args.library is not None and not Path(spec).exists():
            targets.append((spec, str(args.library)))
        elif Path(spec).exists():
            targets.append((spec, None))
        elif "#" in spec:  # LIB#ID, the form commands print library assets by
            lib_path, asset_id = spec.split("#", 1)
            if not Path(lib_path).exists():
                raise no_input(lib_path, "no such library")
            targets.append((asset_id, lib_path))
        else:
            raise no_input(spec, "no such asset file (to name an asset by id, add --library LIB)")
    if not targets:
        raise _nothing_to_run(libraries, skipped, args.select)
    single = len(targets) * len(trackers) == 1
    if (args.rrd or args.mcap) and not single:
        raise UsageError("--rrd and --mcap name one run's files; for batches use --log-dir")
    _check_outputs(args, [a for a, lib in targets if lib is None] + libraries)
    log = args.log or ("all" if single else "failures")
    recover = bool(getattr(args, "recover", False))
    if recover and any(lib is None for _, lib in targets) and args.library is None:
        raise UsageError("--recover replans the rest of the plan from a library: name the asset's library with "
                         "--library LIB", field="recover")
    return [RunJob(asset=a, library=lib, tracker=t, policy_path=str(args.policy) if args.policy else None,
                   seed=args.seed, joint_noise_rad=args.noise, perturb=args.perturb, log_dir=str(args.log_dir), log=log,
                   rrd=str(args.rrd) if args.rrd else None, mcap=str(args.mcap) if args.mcap else None,
                   meshes=args.meshes, recover=recover, recover_with=args.recovery_controller,
                   replan_library=str(args.library) if recover and args.library else None)
            for t in trackers for a, lib in targets]


def _check_policy(policy: Path, trackers: list[str]) -> None:
    """A --policy file exists and each tracker can load it: a usage error naming the file, not a parser's
    exception from inside a worker."""
    from skillmotion_io.core.errors import SkillMotionError
    from skillmotion_runner.jobs import tracker_for

    if not policy.is_file():
        raise no_input(policy, "no such policy file")
    for name in trackers:
        try:
            tracker_for(name, str(policy))
        except SkillMotionError:
            raise
        except Exception as exc:
            raise UsageError(f"tracker {name} cannot load this policy: {type(exc).__name__}: "
                             f"{str(exc).splitlines()[0][:200] if str(exc) else ''}", path=policy,
                             field="--policy") from None


def _check_outputs(args: argparse.Namespace, inputs: list[str]) -> None:
    """The run's log files may be written, before any simulation (the output policy, ``cli.outputs``)."""
    from skillmotion_io.cli.outputs import check_output, check_writable

    named = [(o, p) for o, p in (("--rrd", args.rrd), ("--mcap", args.mcap)) if p is not None]
    for option, path in named:
        if path.suffix != option.replace("--", "."):
            raise UsageError(f"{option} names a {'Rerun recording' if option == '--rrd' else 'MCAP log'}: end it "
                             f"with {option.replace('--', '.')}", path=path, field=option)
    for i, (option, path) in enumerate(named):
        check_output(path, force=args.force, option=option, inputs=inputs, others=[p for _, p in named[:i]])
    if (args.log or "all") != "none" and len(named) < 2:
        check_output(args.log_dir, kind="directory", option="--log-dir", inputs=inputs)
        check_writable(args.log_dir / "run.mcap", "--log-dir")


def tracker_table(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per tracker: episodes, successes, success rate, mean joint error (all episodes and successful ones)."""
    by: dict[str, list[dict]] = defaultdict(list)
    for r in records:
        by[r["tracker"]].append(r)
    rows = []
    for tracker, recs in by.items():
        ran = [r for r in recs if r.get("mean_joint_error") is not None]
        ok = [r for r in ran if r["success"]]
        mean = lambda rs: sum(r["mean_joint_error"] for r in rs) / len(rs) if rs else None  # noqa: E731
        rows.append({"tracker": tracker, "episodes": len(recs), "success": len(ok),
                     "success_rate": len(ok) / len(recs) if recs else 0.0, "mean_joint_error": mean(ran),
                     "mean_joint_error_success": mean(ok), "errors": len(recs) - len(ran)})
    return rows


def _fmt(x: Any, spec: str = ".3f") -> str:
    return "-" if x is None else format(x, spec)


def _run_jobs_for(jobs: list[RunJob]) -> Any:
    """What runs a worker's batch: the runner's ``run_jobs``, or with ``--recover`` the recovery package's."""
    if any(job.recover for job in jobs):
        from skillmotion_runner.recovery.recover_jobs import run_jobs as run_recovering_jobs

        return run_recovering_jobs
    return run_jobs


def run(args: argparse.Namespace) -> int:
    jobs = _jobs(args)
    bar = tqdm(total=len(jobs), desc="running", unit="episode", file=sys.stderr,
               disable=not interactive() or len(jobs) < 2)
    workers = args.workers if len(jobs) > 1 or args.scheduler else 1
    with make_executor(workers, args.scheduler) as executor:
        def done(record: dict[str, Any]) -> None:
            bar.update(1)

        # each worker runs a lockstep batch of jobs (skillmotion_runner.batch); the records in job order: the inputs' order,
        # each input once per tracker (a record's "source" names the file, or the library and id, it ran)
        records = map_batched(_run_jobs_for(jobs), jobs, executor, batch_size_for(len(jobs), executor, workers),
                              on_done=done)
    bar.close()
    if args.tracker is not None:  # an explicit --tracker that a segment table overrode: one line each
        for note in dict.fromkeys(r["tracker_note"] for r in records if r.get("tracker_note")):
            print(f"note: {note}", file=sys.stderr)
    failed_to_run = [r for r in records if r.get("error")]
    unroutable = [r for r in failed_to_run if str(r["error"]).startswith(f"{ROUTING_CODE} ")]
    if unroutable and len(records) == 1 and not args.json:
        error(f"{unroutable[0]['asset']}: {unroutable[0]['error']}")
        return EXIT_USAGE  # a segment names a tracker this runner cannot make: the invocation's problem
    if args.json:
        print_json(records)
        return EXIT_USAGE if unroutable else EXIT_INVALID if failed_to_run else EXIT_OK
    if len(records) == 1:
        print_single(records[0])
    else:
        print(f"{'asset':52} {'tracker':10} {'ok':3} {'fall_s':>7} {'err_rad':>8}")
        for r in records:
            print(f"{r['asset'][-52:]:52} {r['tracker']:10} {'yes' if r['success'] else 'NO':3} "
                  f"{_fmt(r['fall_time'], '.2f'):>7} {_fmt(r['mean_joint_error']):>8}"
                  + (f"  {r['error']}" if r.get("error") else ""))
        print()
        print(f"{'tracker':10} {'episodes':>8} {'success':>8} {'rate':>6} {'mean err':>9} {'err (ok)':>9}")
        for row in tracker_table(records):
            print(f"{row['tracker']:10} {row['episodes']:8d} {row['success']:8d} {row['success_rate']:6.0%} "
                  f"{_fmt(row['mean_joint_error']):>9} {_fmt(row['mean_joint_error_success']):>9}")
        kept = sum(bool(r.get("logs")) for r in records)
        if kept:
            print(f"logs kept for {kept} runs under {args.log_dir}/")
    return EXIT_USAGE if unroutable else EXIT_INVALID if failed_to_run else EXIT_OK


def print_single(r: dict[str, Any]) -> None:
    """The readable summary of one episode record (what ``skillmotion run ASSET`` prints)."""
    if r.get("error"):
        print(f"{r['asset']}: could not run: {r['error']}")
        return
    outcome = "completed" if r["success"] else f"FELL at {r['fall_time']:.2f} s ({r['fall_cause']})"
    print(f"{r['asset']} with {r['tracker']} (seed {r['seed']}): {outcome}")
    print(f"  simulated {r['duration_s']:.2f} of {r['reference_duration_s']:.2f} s in {r['wall_s']:.2f} s wall "
          f"({r['duration_s'] / max(r['wall_s'], 1e-9):.1f}x real time)")
    print(f"  joint error mean {r['mean_joint_error']:.3f} rad, max {r['max_joint_error']:.3f} rad; "
          f"root drift {r['root_drift_m']:.2f} m")
    print(f"  torque mean |tau| {r['torque_mean_abs']:.1f} N m, max {r['torque_max_abs']:.1f} N m, "
          f"{r['torque_saturation']:.1%} of joint-steps at the limit")
    shown = ("perturbation", "push", "tracker_switch", "fall_predicted", "fall_dismissed", "recovery_takeover",
             "recovery_stable", "recovery_failed", "recovery_handback", "replan")
    for e in (e for e in r.get("events", []) if e["kind"] in shown):
        print(f"  {e['kind']} at {e['time']:.2f} s: {e['text']}")
    if r.get("recovery"):
        c = r["recovery"]
        print(f"  recovery: {c['predictions']} predicted, {c['takeovers']} takeovers, {c['caught']} caught, "
              f"{c['replans']} replans; plan completed {sum(c['plan_completed'])}/{len(c['plan'])}")
    for kind, path in r.get("logs", {}).items():
        print(f"  {kind}: {path}")
