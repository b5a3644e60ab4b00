"""``skillmotion rollout``: roll a command-driven policy out into an admitted SkillMotion library."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from skillmotion_io.cli import args as args_
from skillmotion_io.cli.common import EXIT_OK, print_json
from skillmotion_io.core.errors import UsageError
from skillmotion_sources.cli_options import add_ingest_options, finish_command


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "rollout", help="roll out an RL policy under command schedules into a SkillMotion library",
        description="Run a velocity-command policy (default: the set's, holosoma LOCO) in MuJoCo under each "
                    "command schedule of a rollout set and store the body-state trajectory it produced as a "
                    "30 Hz asset (id rl/POLICY/NAME, source kind rl_policy; provenance names the policy file, "
                    "its SHA-256, the commands and the seed). Every asset goes through the library's admission "
                    "gate with motion checks; a rollout in which the policy fell is quarantined. The default "
                    "set is the fixed, seeded LOCO set (sources/rl_policy/loco_rollouts.json).",
        epilog="Exit codes: 0 every rollout ran (some may be quarantined), 1 a rollout failed to run, 2 usage "
               "error. Ids are deterministic: a rerun replaces the assets.")
    p.add_argument("-o", "--output", "--library", dest="library", type=Path, required=True, metavar="LIBRARY")
    p.add_argument("--set", dest="rollout_set", type=Path, metavar="FILE",
                   help="a rollout set file (default: the LOCO set)")
    p.add_argument("--plan", choices=("wide",), help="instead of a set, a plan of --count schedules drawn "
                   "(seeded, deterministic) from the named grammar: speeds, turns in place and while walking, curves, "
                   "stop-and-go, side steps, backwards, diagonals")
    p.add_argument("--count", type=args_.COUNT, default=1000, help="rollouts in the plan (default 1000)")
    p.add_argument("--seed", type=args_.SEED, default=0, help="the plan's seed (default 0)")
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these rollouts (names or globs)")
    p.add_argument("--tracker", metavar="NAME", help="override the set's policy: a tracker name or a declarative "
                                                    "spec (.json) whose observation reads the command")
    p.add_argument("--policy", type=Path, metavar="FILE", help="policy weights for that tracker")
    p.add_argument("--list", action="store_true", help="list the set's rollouts and exit")
    add_ingest_options(p, report_name="rollout_report.json", workers_help="worker processes (default 1)")
    p.set_defaults(func=run)


def _command_text(commands: list[dict[str, float]]) -> str:
    parts = []
    for c in commands:
        moving = {k: v for k, v in c.items() if k in ("vx", "vy", "yaw_rate") and v}
        parts.append(("stand" if not moving else " ".join(f"{k}={v:g}" for k, v in moving.items()))
                     + f" {c['duration_s']:g}s")
    return ", ".join(parts)


def run(args: argparse.Namespace) -> int:

    from skillmotion_sources.rl_policy.convert import convert_rollouts
    from skillmotion_sources.rl_policy.rollout_set import load_rollout_set, select_rollouts
    from skillmotion_sources.rl_policy.schedule_plan import RolloutPlan

    if args.plan and args.rollout_set:
        raise UsageError("give a rollout set (--set) or a plan (--plan), not both", field="plan")
    rset = (RolloutPlan(args.plan, count=args.count, seed=args.seed).rollout_set() if args.plan
            else load_rollout_set(args.rollout_set))
    if args.list:
        if args.json:
            print_json({"policy": rset.policy, "rollouts": [
                {"name": r.name, "seed": r.seed, "duration_s": r.schedule.duration_s,
                 "commands": r.schedule.to_list()} for r in rset.rollouts]})
        else:
            for r in rset.rollouts:
                print(f"{r.name:34} seed {r.seed:<5} {r.schedule.duration_s:4.1f} s  "
                      f"{_command_text(r.schedule.to_list())}")
        return EXIT_OK
    total = len(select_rollouts(rset.rollouts, args.only))
    return finish_command(
        lambda on_done: convert_rollouts(rset, args.library, workers=args.workers,
                                         trackability=args.check_tracking, only=args.only, policy=args.tracker,
                                         policy_path=args.policy, on_done=on_done),
        total, args, desc="rollouts", unit="rollout", summary=_print_summary)


def _print_summary(doc: dict[str, Any]) -> None:
    """One line per moving piece: what was commanded and what the policy achieved (heading frame)."""
    print(f"{'rollout':30} {'status':11} {'commanded vx vy yaw/s':>22} {'achieved vx vy yaw/s':>22}")
    for a in doc["assets"]:
        if a["status"] == "failed":
            print(f"{a['name'][:30]:30} failed      {a['error']}")
            continue
        for i, piece in enumerate(a["achieved"]["pieces"]):
            cmd, got = piece["commanded"], piece["achieved"]
            name, status = (a["name"][:30], a["status"]) if i == 0 else ("", "")
            print(f"{name:30} {status:11} {cmd['vx']:+7.2f}{cmd['vy']:+7.2f}{cmd['yaw_rate']:+8.2f} "
                  f"{got['vx']:+7.2f}{got['vy']:+7.2f}{got['yaw_rate']:+8.2f}")
    print(f"\n{doc['rollouts']} rollouts into {doc['library']} in {doc['seconds']:.1f} s: {doc['admitted']} admitted, "
          f"{doc['repaired']} repaired, {doc['quarantined']} quarantined, {doc['failed']} failed")
    for a in doc["assets"]:
        if a["status"] in ("quarantined", "repaired"):
            print(f"  {a['status']} {a['id']}: {'; '.join(a['reasons'])[:300]}")
