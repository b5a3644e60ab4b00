"""What a planner produces: a :class:`Plan` of ordered library labels.

Every planner (the offline sentence splitter in :mod:`skillmotion_composer.offline`, the LLM client in
:mod:`skillmotion_composer.llm`, the ``--plan a,b`` path in :mod:`skillmotion_composer.planner`) returns the same types, so the
later stages of the composer and the ``compose --json`` report never depend on which planner ran. The
types live here, apart from any planner, so that reading or writing a plan imports no parser and no
HTTP client. :data:`PLAN_SCHEMA` is the fixed shape an LLM planner must reply in.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from skillmotion_composer.vocabulary import Vocabulary

__all__ = ["PLAN_SCHEMA", "Plan", "PlanStep", "Planner"]


@dataclass(frozen=True, kw_only=True)
class PlanStep:
    """One step of a plan, with how it was matched so a user can see what the planner assumed."""

    label: str
    phrase: str
    match: str  # "exact" | "alias" | "fuzzy" | "given" | "llm"
    score: float
    alternatives: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {"label": self.label, "phrase": self.phrase, "match": self.match, "score": self.score,
                "alternatives": list(self.alternatives)}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> PlanStep:
        """The inverse of :meth:`to_dict`; ``alternatives`` may be absent."""
        return cls(label=doc["label"], phrase=doc["phrase"], match=doc["match"], score=float(doc["score"]),
                   alternatives=tuple(doc.get("alternatives", ())))


@dataclass(frozen=True, kw_only=True)
class Plan:
    """The ordered labels for an instruction, plus the evidence behind each of them."""

    instruction: str
    steps: tuple[PlanStep, ...]
    planner: str  # "offline" | "llm" | "given"
    warnings: tuple[str, ...] = ()

    @property
    def labels(self) -> list[str]:
        return [step.label for step in self.steps]

    def to_dict(self) -> dict:
        return {"instruction": self.instruction, "planner": self.planner, "labels": self.labels,
                "steps": [step.to_dict() for step in self.steps], "warnings": list(self.warnings)}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> Plan:
        """The inverse of :meth:`to_dict`. ``labels`` is derived from the steps, so it is not read."""
        return cls(instruction=doc["instruction"], planner=doc["planner"],
                   steps=tuple(PlanStep.from_dict(s) for s in doc["steps"]),
                   warnings=tuple(doc.get("warnings", ())))


@runtime_checkable
class Planner(Protocol):
    """Anything that turns an instruction into a :class:`Plan` over a vocabulary."""

    def plan(self, instruction: str, vocabulary: Vocabulary) -> Plan: ...


#: The shape of an LLM planner reply. Labels are checked against the vocabulary separately, so the
#: schema stays fixed and the error for an unknown label can name the nearest known ones.
PLAN_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "SkillMotion composer plan (LLM planner reply)",
    "type": "object",
    "required": ["steps"],
    "additionalProperties": False,
    "properties": {
        "steps": {
            "type": "array",
            "minItems": 1,
            "items": {
                "type": "object",
                "required": ["label", "phrase"],
                "additionalProperties": False,
                "properties": {
                    "label": {"type": "string", "minLength": 1},
                    "phrase": {"type": "string"},
                },
            },
        },
    },
}
