"""Calibrate the fall predictor: pushed TWIST2 episodes (falls) and plain runs of real clips (false alarms).

A push is a horizontal force on the pelvis (``MjData.xfrc_applied``) for ``push_s`` seconds.
For each episode the script records when the predictor first warned, when the persistent-fall
rule's condition began (the episode record's fall time) and when the rule fired (25 steps later),
and the largest value of each sign. Prints one JSON document.

With ``--recover`` the recovery controller (``skillmotion_runner.recovery.controllers``) takes over at the first warning;
``--recovery-config`` sets its options (a JSON object of ``RecoveryConfig`` fields, e.g.
``'{"strategy": "stand"}'``) and ``--summary`` prints, instead of the episodes, the catch rate
(predicted falls that ended stable / predicted falls) overall and per push force; without ``--recover``
it gives the lead time instead (persistent rule fired minus warning, over warned falls). ``--confirm`` (a JSON
object of ``skillmotion_runner.recovery.config.ConfirmRule`` fields; default the predictor alone, ``{"by_condition":
false, "hold_s": 0}``) says when a warning becomes a takeover: lead times are then the takeover's.

    python bench/studies/fall_prediction.py --clips twist2/example_motions/0807_yanjie_walk_008.pkl \
        --forces 0,200,300,400 --directions 0,90,180
    python bench/studies/fall_prediction.py --clips gmt/motions/walk_stand.pkl --forces 300,400 \
        --directions 0,90,180,270 --recover --recovery-config '{"strategy": "stand"}' --summary
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from skillmotion_runner.falls import PERSIST_STEPS, FallDetector
from skillmotion_runner.recovery.config import (
    DEFAULT_PREDICTOR,
    PREDICTOR_ONLY,
    ConfirmRule,
    PredictorConfig,
    RecoveryConfig,
)
from skillmotion_runner.recovery.controllers.loco import RecoveryController
from skillmotion_runner.recovery.predict import Confirmation, FallPredictor, measure
from skillmotion_runner.reference import Reference
from skillmotion_runner.routing import private_scene
from skillmotion_runner.scene import Scene, build_scene
from skillmotion_runner.stepping import ContactClassifier, initial_state, proprio_of, step_physics
from skillmotion_runner.trackers import make_tracker
from skillmotion_runner.trackers.base import Tracker, TrackerSpec


@dataclass(frozen=True)
class Push:
    force_n: float  # horizontal force on the pelvis
    direction_deg: float  # in the world frame, 0 = +x
    start_s: float
    duration_s: float

    def wrench(self, t: float) -> np.ndarray:
        if not self.start_s <= t < self.start_s + self.duration_s:
            return np.zeros(6)
        a = np.radians(self.direction_deg)
        return np.array([self.force_n * np.cos(a), self.force_n * np.sin(a), 0.0, 0.0, 0.0, 0.0])


def recover(controller: RecoveryController, scene: Scene, d: mujoco.MjData, t: float, push: Push | None,
            in_control: TrackerSpec) -> dict:
    """The recovery controller takes over at ``t`` (the push goes on while it lasts) until stable or failed;
    the record says how fast the pelvis moved then and how many feet were on the floor."""
    at_takeover = {"pelvis_speed_m_s": round(float(np.hypot(d.qvel[0], d.qvel[1])), 3),
                   "feet_down": int(ContactClassifier(scene).classify(d)[0].sum())}
    controller.takeover(scene, d, t, in_control)
    while True:
        d.xfrc_applied[1] = push.wrench(controller.t) if push else 0.0
        status = controller.step()
        if status.state != "running":
            break
    controller.hand_back()
    return {**status.to_dict(), "takeover": at_takeover}


def pushed_episode(reference: Reference, tracker: Tracker, push: Push | None,
                   config: PredictorConfig = DEFAULT_PREDICTOR, with_series: bool = False,
                   recovery: RecoveryController | None = None, confirm: ConfirmRule = PREDICTOR_ONLY) -> dict:
    """One episode with an optional push: first warning (the first ``confirm`` confirms), fall, and the
    largest value of each sign."""
    spec = tracker.spec
    scene = private_scene(spec) if recovery is not None else build_scene(spec.scene_config())
    m, d = scene.model, scene.new_data()
    initial_state(scene, d, reference, np.random.default_rng(0), 0.0)
    dt = spec.control_dt
    contacts, falls = ContactClassifier(scene), FallDetector(control_dt=dt)
    predictor = FallPredictor(scene, dt, config)
    confirmation = Confirmation(confirm, dt)
    proprio = proprio_of(scene, d)
    tracker.reset(reference, proprio)
    warned: dict | None = None
    fall = None
    peak: dict[str, float] = {}
    series: list[list[float]] = []
    for k in range(int(np.floor(reference.duration_s / dt + 1e-9))):
        t = k * dt
        target, _ = tracker.act(t, proprio)
        d.xfrc_applied[1] = push.wrench(t) if push else 0.0
        d.ctrl[:] = target
        step_physics(m, d, spec.decimation)
        proprio = proprio_of(scene, d)
        ref = reference.at(t + dt)
        feet, bad, brief = contacts.classify(d)
        low = partial(reference.lowest_z, ref.frame)
        pred = predictor.update(t + dt, measure(m, d, feet), ref, low)
        cause = falls.condition(float(proprio.root_pos[2]), float(ref.root_pos[2]), bad, brief, ref_low_z=low)
        if confirmation.update(pred is not None, cause is not None) and pred is not None and warned is None:
            warned = {"time": pred.time, "issued": round(t + dt, 4), "cause": pred.cause}
            if recovery is not None:
                warned["recovery"] = recover(recovery, scene, d, t + dt, push, spec)
                break
        series.append([round(t + dt, 3), *(round(v, 4) for v in predictor.last_values.values())])
        for key, v in predictor.last_values.items():
            peak[key] = max(peak.get(key, -np.inf), v)
        fall = falls.update(t + dt, cause)
        if fall is not None:
            break
    return {"asset": reference.name, "push": push.__dict__ if push else None, "warned": warned,
            "fall_time": fall[0] if fall else None, "fall_cause": fall[1] if fall else None,
            "rule_fired": fall[0] + (PERSIST_STEPS - 1) * dt if fall else None,
            "peak": {k: round(v, 4) for k, v in peak.items()},
            **({"series": {"columns": ["t", *predictor.last_values], "rows": series}} if with_series else {})}


def summary(episodes: list[dict], config: RecoveryConfig | None) -> dict:
    """Catch rate of the recovery: predicted falls (warned episodes) that ended stable, overall and per force."""
    def rate(eps: list[dict]) -> dict:
        warned = [e for e in eps if e["warned"] is not None]
        caught = sum(1 for e in warned if e["warned"].get("recovery", {}).get("state") == "stable")
        lead = [e["rule_fired"] - e["warned"]["issued"] for e in warned if e["fall_time"] is not None]
        return {"episodes": len(eps), "predicted": len(warned), "caught": caught,
                "catch_rate": round(caught / len(warned), 4) if warned else None,
                "fell": sum(1 for e in eps if e["fall_time"] is not None),
                "lead_s": {"median": round(float(np.median(lead)), 3), "least": round(min(lead), 3)} if lead else None}

    forces = sorted({e["push"]["force_n"] if e["push"] else 0.0 for e in episodes})
    return {"recovery": config.to_dict() if config else None, **rate(episodes),
            "per_force": {f"{f:g}": rate([e for e in episodes if (e["push"]["force_n"] if e["push"] else 0.0) == f])
                          for f in forces}}



def _json_option(ap: argparse.ArgumentParser, flag: str, text: str, cls: Any) -> Any:
    """``cls.from_dict`` of the JSON object given to ``flag``; a usage error naming the flag otherwise."""
    try:
        doc = json.loads(text)
        if not isinstance(doc, dict):
            raise ValueError(f"not a JSON object of {cls.__name__} fields")
        return cls.from_dict(doc)
    except (ValueError, TypeError) as exc:
        ap.error(f"{flag}: {exc}")

def main(argv: list[str] | None = None) -> int:
    from skillmotion_bench.driver import DEFAULT_MOTIONS
    from skillmotion_io.ingest.convert_job import SourceFile, convert_file

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motions", type=Path, default=DEFAULT_MOTIONS)
    ap.add_argument("--clips", required=True, help="comma-separated paths under --motions")
    ap.add_argument("--forces", default="0", help="comma-separated push forces (N); 0: a plain run")
    ap.add_argument("--directions", default="0", help="comma-separated push directions (deg)")
    ap.add_argument("--push-start", type=float, default=1.0)
    ap.add_argument("--push-s", type=float, default=0.2)
    ap.add_argument("--tracker", default="twist2")
    ap.add_argument("--series", action="store_true", help="record every step's signs (for calibration)")
    ap.add_argument("--recover", action="store_true", help="on a prediction, the recovery controller takes over")
    ap.add_argument("--recovery-config", default="{}", help="JSON object of RecoveryConfig fields (with --recover)")
    ap.add_argument("--summary", action="store_true", help="print the catch rate instead of the episodes")
    ap.add_argument("--predictor-config", default="{}", help="JSON object of PredictorConfig fields (thresholds)")
    ap.add_argument("--confirm", default='{"by_condition": false, "hold_s": 0}',
                    help="JSON object of ConfirmRule fields: when a warning becomes a takeover")
    args = ap.parse_args(argv)
    out = []
    config = _json_option(ap, "--recovery-config", args.recovery_config, RecoveryConfig)
    predictor = _json_option(ap, "--predictor-config", args.predictor_config, PredictorConfig)
    confirm = _json_option(ap, "--confirm", args.confirm, ConfirmRule)
    controller = RecoveryController(config=config) if args.recover else None
    for rel in args.clips.split(","):
        res = convert_file(SourceFile(path=args.motions / rel, dataset=rel.split("/")[0], licence=None, explicit=True))
        if res.error is not None:
            print(f"{rel}: {res.error}", file=sys.stderr)
            return 1
        for asset in res.assets:
            ref = Reference.of_asset(asset)
            for f in (float(x) for x in args.forces.split(",")):
                for a in ([0.0] if f == 0 else [float(x) for x in args.directions.split(",")]):
                    push = Push(f, a, args.push_start, args.push_s) if f > 0 else None
                    out.append(pushed_episode(ref, make_tracker(args.tracker), push, predictor,
                                              with_series=args.series, recovery=controller, confirm=confirm))
    print(json.dumps(summary(out, config if args.recover else None) if args.summary else out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
