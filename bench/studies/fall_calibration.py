"""Calibrate the fall predictor's thresholds against false alarms on plain composed runs.

A false alarm is a prediction in an episode the tracker completes without help. The pushed
clips of ``fall_prediction`` say how early real falls are predicted; this script says how
often plain runs are warned: CHOREO compositions of the long-horizon manifest's tasks, run with
TWIST2 under a perturbation profile (default the benchmark's ``push``) through the stepping core,
the predictor's values recorded every step. Tasks split by a hash of their id into a calibration
half and a held-out half; the benchmark's ``--budget small`` tasks are always held out. Each
candidate (the default thresholds with the rotation and tilt signs scaled by a factor) is judged
again on the recorded values (``skillmotion_runner.recovery.predict.first_warning``); the chosen one is the
smallest factor with no warning on a completed calibration run. The fall condition of
``skillmotion_runner.falls`` is recorded too, so the confirmation rules (``skillmotion_runner.recovery.config.ConfirmRule``:
the predictor alone, confirmed by the fall condition, confirmed by a hold time) are judged on the
same runs (``first_takeover``). Prints one JSON document.

    python bench/studies/fall_calibration.py --tasks 48 --scales 1,1.25,1.5,1.75,2 --holds 0.2,0.3,0.5
"""

from __future__ import annotations

import argparse
import json
import zlib
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np
from tqdm import tqdm

from skillmotion_runner.g1_constants import JOINT_NAMES
from skillmotion_runner.recovery.config import DEFAULT_PREDICTOR, PREDICTOR_ONLY, ConfirmRule, PredictorConfig
from skillmotion_runner.recovery.predict import FallPredictor, first_takeover, first_warning, measure

LEG_JOINTS = [i for i, n in enumerate(JOINT_NAMES) if n.split("_")[1] in ("hip", "knee", "ankle")]  # hips, knees, ankles
SCALED = ("tilt_excess_rad", "angmom", "joint_tilt_rad", "joint_angmom")  # the signs a dynamic skill raises


def scaled(config: PredictorConfig, factor: float) -> PredictorConfig:
    """``config`` with the rotation and tilt thresholds times ``factor``."""
    return replace(config, **{k: getattr(config, k) * factor for k in SCALED})


def plain_run(task: dict, library: str, perturb: str, seed: int) -> dict[str, Any]:
    """One plain (unsupervised) CHOREO episode of ``task`` with TWIST2: completed or not, and the
    predictor's values at every control step."""
    from skillmotion_bench import long_horizon as lh
    from skillmotion_runner.execute import advance
    from skillmotion_runner.jobs import tracker_for
    from skillmotion_runner.stepping import Episode

    job = lh.EpisodeJob(task_id=task["id"], plan=tuple(task["plan"]), method="choreo", variant="choreo",
                        library=library, seed=seed, perturb=perturb, joint_noise_rad=0.02)
    c = lh._compose(job)
    if c.episode is None:
        return {"task_id": task["id"], "composed": False}
    reference, config = c.episode
    tracker = tracker_for("twist2")
    ep = Episode(reference, tracker.spec, config)
    tracker.reset(reference, ep.observation)
    predictor = FallPredictor(ep.scene, ep.dt, DEFAULT_PREDICTOR)
    series = []
    while not ep.done:
        advance(ep, tracker)
        if ep.done and ep.fall is None:
            break
        low = None if ep.ref_low_z is None else partial(ep.ref_low_z, ep.ref.frame)
        predictor.update(ep.t, measure(ep.model, ep.data, ep.feet), ep.ref, low)
        series.append({**{k: round(v, 5) for k, v in predictor.last_values.items()},
                       **{k: round(v, 5) for k, v in tracking_values(ep).items()},
                       "condition": float(ep.fall_condition is not None)})
    return {"task_id": task["id"], "composed": True, "completed": ep.fall is None and ep.failure is None,
            "series": series}


def tracking_values(ep: Any) -> dict[str, float]:
    """Signs of a robot not following its reference, beyond the predictor's (which ``judge`` ignores):
    mean absolute joint error (all joints, the legs'), the actuators' mean effort as a share of their
    force limit and the share at the limit, the pelvis's horizontal velocity error and its horizontal
    distance from the reference root. Recorded so that ``fall_signs`` can ask whether any of them
    warns earlier than the predictor."""
    p, r = ep.proprio, ep.ref
    err = np.abs(np.asarray(p.q) - np.asarray(r.joint_pos))
    limit = np.maximum(np.abs(ep.model.actuator_forcerange[:, 1]), 1e-9)
    effort = np.abs(ep.data.actuator_force) / limit
    return {"joint_error_rad": float(err.mean()), "leg_joint_error_rad": float(err[LEG_JOINTS].mean()),
            "effort_frac": float(effort.mean()), "saturated_frac": float(np.mean(effort >= 0.98)),
            "velocity_error_m_s": float(np.hypot(*(np.asarray(p.root_lin_vel)[:2] - np.asarray(r.root_lin_vel)[:2]))),
            "drift_m": float(np.hypot(*(np.asarray(p.root_pos)[:2] - np.asarray(r.root_pos)[:2])))}


def false_alarms(runs: list[dict], config: PredictorConfig, rule: ConfirmRule | None = None,
                 control_dt: float = 0.02) -> dict[str, Any]:
    """Completed runs that ``config`` warns (a false alarm each), and falls it warns; with ``rule``, those
    it would take over in (``first_takeover``)."""
    def hit(series: list) -> bool:
        if rule is None:
            return first_warning(series, config) is not None
        return first_takeover(series, config, rule, control_dt) is not None

    done = [r for r in runs if r.get("composed") and r["completed"]]
    fell = [r for r in runs if r.get("composed") and not r["completed"]]
    warned = [r["task_id"] for r in done if hit(r["series"])]
    return {"completed": len(done), "false_alarms": len(warned), "warned_tasks": warned, "fell": len(fell),
            "falls_warned": sum(1 for r in fell if hit(r["series"]))}


def confirm_rules(holds: list[float]) -> dict[str, ConfirmRule]:
    """The rules judged: the predictor alone, the fall condition alone, each hold time alone and with it."""
    rules = {"predictor_only": PREDICTOR_ONLY, "condition": ConfirmRule(by_condition=True, hold_s=float("inf"))}
    for h in holds:
        rules[f"hold_{h:g}"] = ConfirmRule(by_condition=False, hold_s=h)
        rules[f"condition_or_hold_{h:g}"] = ConfirmRule(by_condition=True, hold_s=h)
    return rules


def main(argv: list[str] | None = None) -> int:
    from skillmotion_bench import protocol
    from skillmotion_bench import tasks as task_mod

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--library", default="bench/out/library.skm-lib",
                    help="the benchmark library (default: where bench long-horizon builds it, under the current folder)")
    ap.add_argument("--tasks", type=int, default=48, help="manifest tasks to run at most (plan lengths in turn)")
    ap.add_argument("--perturb", default="push")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scales", default="1,1.25,1.5,1.75,2", help="comma-separated threshold factors to judge")
    ap.add_argument("--holds", default="0.2,0.3,0.5", help="comma-separated confirmation hold times (s) to judge")
    args = ap.parse_args(argv)
    lib = args.library
    manifest = task_mod.load_manifest(task_mod.MANIFEST)
    small = {t["id"] for t in protocol.from_args(argparse.Namespace(budget="small")).select(manifest, [])}
    rank = {t["id"]: sum(1 for u in manifest[:i] if len(u["plan"]) == len(t["plan"])) for i, t in enumerate(manifest)}
    manifest = sorted(manifest, key=lambda t: (rank[t["id"]], len(t["plan"])))[:args.tasks]  # lengths in turn
    half = lambda t: "held_out" if t["id"] in small or zlib.crc32(t["id"].encode()) % 2 else "calibration"  # noqa
    runs: dict[str, list[dict]] = {"calibration": [], "held_out": []}
    for t in tqdm(manifest, desc="plain runs", unit="episode"):
        runs[half(t)].append(plain_run(t, lib, args.perturb, args.seed))
    factors = [float(x) for x in args.scales.split(",")]
    table = {f"{f:g}": {h: false_alarms(rs, scaled(DEFAULT_PREDICTOR, f)) for h, rs in runs.items()} for f in factors}
    rules = confirm_rules([float(x) for x in args.holds.split(",")])
    by_rule = {name: {h: false_alarms(rs, DEFAULT_PREDICTOR, rule) for h, rs in runs.items()}
               for name, rule in rules.items()}
    chosen = next((f for f in factors if table[f"{f:g}"]["calibration"]["false_alarms"] == 0), None)
    print(json.dumps({"perturb": args.perturb, "seed": args.seed, "library": lib,
                      "tasks": {h: [r["task_id"] for r in rs] for h, rs in runs.items()},
                      "by_factor": table, "by_confirm_rule": by_rule, "chosen_factor": chosen,
                      "chosen": scaled(DEFAULT_PREDICTOR, chosen).to_dict() if chosen else None}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
