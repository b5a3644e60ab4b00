"""Rollout plans: N seeded schedules drawn from a grammar, as a rollout set.

``RolloutPlan("wide", count=1000, seed=0)`` is deterministic: rollout ``i`` depends only on
the plan's name, seed and ``i`` (:func:`skillmotion_sources.rl_policy.schedule_grammar.draw`), so a plan
of 100 is the first 100 of a plan of 1000 and a killed build of the larger one reuses what
the smaller one admitted. ``skillmotion rollout --plan wide --count N --seed S`` runs one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from skillmotion_io.core.errors import UsageError
from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_sources.rl_policy.policy import DEFAULT_POLICY
from skillmotion_sources.rl_policy.rollout_set import SET_FORMAT, RolloutSet, RolloutSpec
from skillmotion_sources.rl_policy.schedule_grammar import draw
from skillmotion_sources.rl_policy.simulate import JOINT_NOISE_RAD, SETTLE_S

PLANS = ("wide",)  # the grammars a plan may name
MAX_COUNT = 100_000


def _unknown_plan_keys(keys: list[str]) -> None:
    raise UsageError(f"unknown rollout plan keys {keys}", field="plan")


@dataclass(frozen=True)
class RolloutPlan(JsonRecord, coerce="read", unknown=_unknown_plan_keys):
    """``count`` rollouts of the grammar ``name`` seeded ``seed``, for ``policy``."""

    name: str = field(default="wide", metadata=codec(key="plan", decode=str))
    count: int = 1000
    seed: int = 0
    policy: str = field(default=DEFAULT_POLICY, metadata=codec(decode=str))

    def __post_init__(self) -> None:
        if self.name not in PLANS:
            raise UsageError(f"unknown rollout plan {self.name!r} (known: {', '.join(PLANS)})", field="plan")
        if not 1 <= self.count <= MAX_COUNT:
            raise UsageError(f"a plan's count must be between 1 and {MAX_COUNT}, not {self.count}", field="count")
        if self.seed < 0:
            raise UsageError(f"a plan's seed must not be negative, not {self.seed}", field="seed")


    def rollout_name(self, index: int, kind: str) -> str:
        """``wide-s0-00042-curve``: the plan, its seed, the index and the kind (the asset id's last part)."""
        return f"{self.name}-s{self.seed}-{index:05d}-{kind.replace('_', '-')}"

    def specs(self) -> tuple[RolloutSpec, ...]:
        out = []
        for i in range(self.count):
            kind, schedule, seed = draw(self.seed, i)
            out.append(RolloutSpec(name=self.rollout_name(i, kind), schedule=schedule, seed=seed,
                                   joint_noise_rad=JOINT_NOISE_RAD))
        return tuple(out)

    def rollout_set(self) -> RolloutSet:
        """The plan as a rollout set (what ``convert_rollouts`` and the rollout jobs take)."""
        return RolloutSet(policy=self.policy, rollouts=self.specs(), settle_s=SETTLE_S,
                          description=f"{self.count} rollouts drawn from the {self.name!r} schedule grammar, "
                                      f"seed {self.seed}")

    def to_set_document(self) -> dict[str, Any]:
        """The plan written out as a rollout-set file (``skillmotion rollout --set`` reads it back)."""
        rset = self.rollout_set()
        return {"format": SET_FORMAT, "version": 1, "policy": rset.policy, "description": rset.description,
                "generated_by": self.to_dict(), "joint_noise_rad": JOINT_NOISE_RAD, "settle_s": rset.settle_s,
                "rollouts": [{"name": s.name, "seed": s.seed, **s.schedule.to_dict()} for s in rset.rollouts]}
