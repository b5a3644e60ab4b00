"""Recovery controllers compared on a long-horizon run's own episodes: the plain CHOREO falls, and completed ones.

    python bench/studies/recovery_trial.py --records bench/out/long_horizon_sim2real_x3/records.jsonl \
        --falls 12 --completed 16 --controllers tracker,loco,auto

From a ``bench long-horizon`` records file it takes the plain CHOREO episodes that fell (up to
``--falls``) and some it completed (up to ``--completed``), composes each again exactly as the
benchmark did (same task, trial seed, perturbation draw and initial noise), and runs it under the
supervisor with each recovery controller (``RecoveryConfig.controller``) and the default predictor
and confirmation. Per controller: takeovers, catches, completed plans among the falls (saves), and
among the completed episodes those with a takeover (false alarms) and those no longer completed
(losses). ``--predictor``, ``--confirm``, ``--recovery`` and ``--lookahead`` change the policy's
settings; ``--only TASK:SEED,...`` picks episodes by name (e.g. those an arm saved or lost, which its
report lists). Episodes run through the shared executor (``--workers``). Faster than the whole arm,
for choosing settings; the arm itself is the measurement.

``--lead S,...`` replaces the predictor, for the falls only: the controller takes over ``S`` seconds
before the plain run's fall time (the onset of its fall condition; up to then the episode is the plain
one, step for step), and from its first takeover on the default predictor watches. Saves at a lead are
what a predictor that warned that early, in exactly these episodes and no others, would let the
controller make: a bound on what any predictor gives this controller.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import sys
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

from tqdm import tqdm

from skillmotion_io.executor import make_executor, map_unordered
from skillmotion_runner.recovery.config import PredictorConfig
from skillmotion_runner.recovery.predict import FallPredictor, Prediction


def cases(records: Path, falls: int | None, completed: int, only: frozenset[str] = frozenset(),
          tasks: str = "*") -> list[dict[str, Any]]:
    """The plain CHOREO episodes of ``records`` to try: falls first (``falls`` at most; None: all), then
    ``completed`` completed ones, of the tasks whose id matches the glob ``tasks``; with ``only``
    (``TASK:SEED`` names), just those episodes."""
    rows = [json.loads(line) for line in records.read_text().splitlines() if line.strip()]
    plain = [r for r in rows if r.get("variant") == "choreo" and not r.get("error")
             and fnmatch.fnmatchcase(r["task_id"], tasks)]
    if only:
        plain = [r for r in plain if f"{r['task_id']}:{r['seed']}" in only]
    fell = [r for r in plain if not r["success"]][:falls]
    done = [r for r in plain if r["success"]][:completed]
    return [{"task_id": r["task_id"], "plan": r["plan"], "seed": r["seed"], "perturb": r.get("perturb", "nominal"),
             "joint_noise_rad": r.get("joint_noise_rad", 0.0), "plain_success": r["success"],
             "plain_fall_time": r.get("fall_time")}
            for r in fell + done]


def policy_for(controller: str, predictor: dict[str, Any] | None = None, confirm: dict[str, Any] | None = None,
               recovery: dict[str, Any] | None = None, lookahead: dict[str, Any] | None = None) -> Any:
    """The supervisor's default recovery policy with ``controller`` and these settings changed; ``ValueError``
    naming the field where one is unknown or out of range."""
    from skillmotion_runner.recovery.config import (
        DEFAULT_POLICY,
        ConfirmRule,
        LookaheadConfig,
        PredictorConfig,
        RecoveryConfig,
    )

    settings = RecoveryConfig.from_dict({**DEFAULT_POLICY.recovery.to_dict(), **(recovery or {}), "controller": controller})
    return replace(DEFAULT_POLICY, recovery=settings,
                   predictor=PredictorConfig.from_dict({**DEFAULT_POLICY.predictor.to_dict(), **(predictor or {})}),
                   confirm=ConfirmRule.from_dict(confirm) if confirm is not None else DEFAULT_POLICY.confirm,
                   lookahead=LookaheadConfig.from_dict({**DEFAULT_POLICY.lookahead.to_dict(), **(lookahead or {})}))


class ScheduledPredictor(FallPredictor):
    """Predicts a fall at episode time ``at``, once and with no sign before it; then as ``FallPredictor``."""

    def __init__(self, scene: Any, control_dt: float, config: PredictorConfig, at: float) -> None:
        self.at, self.fired = at, False
        super().__init__(scene, control_dt, config)

    def update(self, t: float, measured: Any, reference: Any, ref_low_z: Any = None) -> Prediction | None:
        if self.fired:
            return super().update(t, measured, reference, ref_low_z)
        if t + 1e-9 < self.at:
            return None
        self.fired = True
        return Prediction(time=t, cause=f"scheduled takeover at {self.at:.2f} s", values={})


def trial(case: dict[str, Any], library: str, controller: str, predictor: dict[str, Any] | None = None,
          confirm: dict[str, Any] | None = None, recovery: dict[str, Any] | None = None,
          lookahead: dict[str, Any] | None = None, lead: float | None = None) -> dict[str, Any]:
    """One case under the recovery arm with ``controller``: its success and recovery counts. With ``lead``
    (s; falls only) the takeover is scheduled that long before the plain run's fall time."""
    from skillmotion_bench import long_horizon as lh
    from skillmotion_bench.arms import run_arm

    job = lh.EpisodeJob(task_id=case["task_id"], plan=tuple(case["plan"]), method="choreo", variant="recovery",
                        library=library, seed=case["seed"], perturb=case["perturb"],
                        joint_noise_rad=case["joint_noise_rad"])
    c = lh._compose(job)
    if c.episode is None:
        return {**case, "controller": controller, "composed": False}
    config, _ = lh.bench_composer("recovery", "twist2")
    make = None
    if lead is not None:
        at = max(float(case["plain_fall_time"]) - lead, 0.0)
        make = partial(ScheduledPredictor, at=at)
    out = run_arm("recovery", c.composed.asset, c.source, config, c.episode[1], "twist2",
                  policy=policy_for(controller, predictor, confirm, recovery, lookahead), make_predictor=make)
    rec = out.get("recovery") or {}
    return {**case, "controller": controller if lead is None else f"{controller}, lead {lead:g} s",
            "composed": True, "success": bool(out["success"]),
            "fall_cause": out.get("fall_cause"),
            **{k: rec.get(k, 0) for k in ("predictions", "lookaheads", "dismissed", "takeovers", "caught", "failed", "handbacks", "replans")},
            "recoveries": [{k: r.get(k) for k in ("controller", "drift_m_s", "takeover_s", "state", "elapsed_s",
                                                  "reason", "pose_error_rad", "predicted")} for r in rec.get("recoveries", [])]}


def _trial(job: tuple[Any, ...]) -> dict[str, Any]:
    """``trial`` on one (case, library, controller, predictor, confirm, recovery, lookahead, lead): an executor's job."""
    return trial(*job)


def summary(results: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    for r in results:
        if not r.get("composed"):
            continue
        s = out.setdefault(r["controller"], {"falls": 0, "saved": 0, "completed": 0, "false_alarms": 0, "lost": 0,
                                             "takeovers": 0, "caught": 0})
        s["takeovers"] += r["takeovers"]
        s["caught"] += r["caught"]
        if r["plain_success"]:
            s["completed"] += 1
            s["false_alarms"] += r["takeovers"] > 0
            s["lost"] += not r["success"]
        else:
            s["falls"] += 1
            s["saved"] += r["success"]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python bench/studies/recovery_trial.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--records", type=Path, required=True, help="a bench long-horizon records.jsonl")
    ap.add_argument("--library", default="bench/out/library.skm-lib", help="the library the run composed from")
    ap.add_argument("--falls", type=int, default=12, help="plain CHOREO falls to try (default 12)")
    ap.add_argument("--completed", type=int, default=16, help="completed plain CHOREO episodes to try (default 16)")
    ap.add_argument("--tasks", default="*", metavar="GLOB",
                    help="only tasks whose id matches, e.g. 'lh-*' for the manifest's (default: every task)")
    ap.add_argument("--only", default="", metavar="TASK:SEED,...",
                    help="just these episodes (e.g. lh-5-006:1), falls and completed alike")
    ap.add_argument("--controllers", default="tracker,loco,auto", help="RecoveryConfig.controller values")
    ap.add_argument("--predictor", type=json.loads, default={}, metavar="JSON",
                    help='predictor thresholds to change, e.g. \'{"tilt_excess_rad": 0.35}\' (skillmotion_runner.recovery.config.PredictorConfig)')
    ap.add_argument("--confirm", type=json.loads, default=None, metavar="JSON",
                    help='a confirmation rule instead of the default (every prediction takes over), e.g. '
                         '\'{"by_condition": true, "hold_s": 0.1}\' (skillmotion_runner.recovery.config.ConfirmRule)')
    ap.add_argument("--recovery", type=json.loads, default={}, metavar="JSON",
                    help='recovery settings to change, e.g. \'{"settle_s": 0.6}\' (skillmotion_runner.recovery.config.RecoveryConfig)')
    ap.add_argument("--lookahead", type=json.loads, default={}, metavar="JSON",
                    help='look-ahead settings to change, e.g. \'{"horizon_s": 1.0}\' (skillmotion_runner.recovery.config.LookaheadConfig)')
    ap.add_argument("--lead", default="", metavar="S,...",
                    help="falls only: take over S seconds before the plain run's fall time instead of when predicted "
                         "(a bound on what any predictor gives the controller; module docstring)")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: the shared executor's, one per core)")
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    args = ap.parse_args(argv)
    if not args.records.is_file():
        ap.error(f"--records {args.records}: no such file")
    for controller in args.controllers.split(","):  # bad settings are a usage error here, not a worker's traceback
        try:
            policy_for(controller, args.predictor, args.confirm, args.recovery, args.lookahead)
        except (ValueError, TypeError) as exc:
            ap.error(str(exc))
    try:
        leads: list[float | None] = [float(x) for x in args.lead.split(",") if x] or [None]
    except ValueError:
        ap.error(f"--lead {args.lead!r}: not a list of seconds")
    if any(x is not None and x < 0 for x in leads):
        ap.error(f"--lead {args.lead!r}: a lead is at least 0 s")
    only = frozenset(x for x in args.only.split(",") if x)
    picked = cases(args.records, args.falls, args.completed, only, args.tasks)
    if leads != [None]:
        picked = [c for c in picked if not c["plain_success"] and c["plain_fall_time"] is not None]
    jobs = [(c, args.library, k, args.predictor, args.confirm, args.recovery, args.lookahead, lead)
            for lead in leads for k in args.controllers.split(",") for c in picked]
    with tqdm(total=len(jobs), desc="recovery trials", unit="episode", file=sys.stderr, disable=args.json) as bar, \
            make_executor(args.workers) as executor:
        results = map_unordered(_trial, jobs, executor, on_done=lambda _: bar.update())
    doc = {"records": str(args.records), "predictor": args.predictor, "confirm": args.confirm, "recovery": args.recovery, "lookahead": args.lookahead, "summary": summary(results), "trials": results}
    if args.json:
        print(json.dumps(doc))
        return 0
    print("| controller | falls saved | takeovers caught | completed runs with a takeover | completed runs lost |")
    print("|---|---|---|---|---|")
    for k, s in doc["summary"].items():
        alarms, lost = (f"{s['false_alarms']}/{s['completed']}", f"{s['lost']}/{s['completed']}") if s["completed"] \
            else ("-", "-")
        print(f"| {k} | {s['saved']}/{s['falls']} | {s['caught']}/{s['takeovers']} | {alarms} | {lost} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
