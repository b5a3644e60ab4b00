"""Rollout sets: named, seeded command schedules in a JSON file (the fixed LOCO set is ``loco_rollouts.json``)."""

from __future__ import annotations

import fnmatch
import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from skillmotion_io.core.errors import UsageError
from skillmotion_sources.rl_policy.policy import DEFAULT_POLICY
from skillmotion_sources.rl_policy.schedule import CommandSchedule
from skillmotion_sources.rl_policy.simulate import JOINT_NOISE_RAD, SETTLE_S

DEFAULT_SET = Path(__file__).with_name("loco_rollouts.json")
SET_FORMAT = "skillmotion.rollout-set"


@dataclass(frozen=True)
class RolloutSpec:
    """One named, seeded rollout of a set."""

    name: str
    schedule: CommandSchedule
    seed: int
    joint_noise_rad: float = JOINT_NOISE_RAD
    label: str | None = None
    aliases: tuple[str, ...] | None = None


@dataclass(frozen=True)
class RolloutSet:
    policy: str
    rollouts: tuple[RolloutSpec, ...]
    settle_s: float = SETTLE_S
    description: str = ""


def load_rollout_set(path: str | Path | None = None) -> RolloutSet:
    """A rollout set file (default: the fixed LOCO set beside this module).

    Format: ``{"format": "skillmotion.rollout-set", "version": 1, "policy": NAME,
    "joint_noise_rad": 0.01, "settle_s": 0.1, "rollouts": [{"name", "seed",
    "stand_start_s", "commands": [{"duration_s", "vx", "vy", "yaw_rate"}], "stand_end_s",
    optional "label", "aliases", "joint_noise_rad"}]}``.
    """
    where = Path(path) if path is not None else DEFAULT_SET
    try:
        doc = json.loads(where.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise UsageError(f"cannot read rollout set: {exc}", path=str(where)) from None
    if doc.get("format") != SET_FORMAT:
        raise UsageError(f"not a rollout set (format is not {SET_FORMAT!r})", path=str(where), field="format")
    noise = float(doc.get("joint_noise_rad", JOINT_NOISE_RAD))
    specs, seen = [], set()
    for i, r in enumerate(doc.get("rollouts", [])):
        try:
            spec = RolloutSpec(name=str(r["name"]), schedule=CommandSchedule.from_dict(r), seed=int(r["seed"]),
                               joint_noise_rad=float(r.get("joint_noise_rad", noise)), label=r.get("label"),
                               aliases=tuple(r["aliases"]) if "aliases" in r else None)
        except (KeyError, TypeError, ValueError, UsageError) as exc:
            raise UsageError(f"rollout {i}: {exc}", path=str(where), field=f"rollouts/{i}") from None
        if spec.name in seen:
            raise UsageError(f"rollout name {spec.name!r} given twice", path=str(where), field=f"rollouts/{i}")
        seen.add(spec.name)
        specs.append(spec)
    policy = str(doc.get("policy", DEFAULT_POLICY))
    if policy.endswith(".json") and not Path(policy).is_absolute():
        policy = str(where.parent / policy)
    return RolloutSet(policy=policy, rollouts=tuple(specs), settle_s=float(doc.get("settle_s", SETTLE_S)),
                      description=str(doc.get("description", "")))



def select_rollouts(rollouts: Iterable[RolloutSpec], only: Iterable[str] | None) -> list[RolloutSpec]:
    """The rollouts whose names match any of ``only`` (names or globs; all when empty)."""
    specs = list(rollouts)
    if not only:
        return specs
    patterns = list(only)
    chosen = [s for s in specs if any(fnmatch.fnmatchcase(s.name, p) for p in patterns)]
    unmatched = [p for p in patterns if not any(fnmatch.fnmatchcase(s.name, p) for s in specs)]
    if unmatched:
        raise UsageError(f"no rollout named {unmatched[0]!r} in the set", field="only")
    return chosen

