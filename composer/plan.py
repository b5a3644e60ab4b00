"""What a planner produces: a :class:`Plan` of ordered library labels.

Every planner (the offline sentence splitter in :mod:`skillmotion_composer.offline`, the LLM client in
:mod:`skillmotion_composer.llm`, the ``--plan a,b`` path in :mod:`skillmotion_composer.planner`) returns the same types, so the
later stages of the composer and the ``compose --json`` report never depend on which planner ran. The
types live here, apart from any planner, so that reading or writing a plan imports no parser and no
HTTP client. :data:`PLAN_SCHEMA` is the fixed shape an LLM planner must reply in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from skillmotion_io.core.records import JsonRecord

if TYPE_CHECKING:
    from skillmotion_composer.vocabulary import Vocabulary

__all__ = ["PLAN_SCHEMA", "Plan", "PlanStep", "Planner"]


@dataclass(frozen=True, kw_only=True)
class PlanStep(JsonRecord, coerce="read"):
    """One step of a plan, with how it was matched so a user can see what the planner assumed."""

    label: str
    phrase: str
    match: str  # "exact" | "alias" | "fuzzy" | "given" | "llm"
    score: float
    alternatives: tuple[str, ...] = ()  # may be absent when read


@dataclass(frozen=True, kw_only=True)
class Plan(JsonRecord, order=("instruction", "planner", "labels", "steps", "warnings")):
    """The ordered labels for an instruction, plus the evidence behind each of them.

    ``labels`` is written for readers of the report and derived from the steps, so it is not read back.
    """

    instruction: str
    steps: tuple[PlanStep, ...]
    planner: str  # "offline" | "llm" | "given"
    warnings: tuple[str, ...] = ()

    @property
    def labels(self) -> list[str]:
        return [step.label for step in self.steps]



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
