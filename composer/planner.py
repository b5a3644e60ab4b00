"""The planner stage of the composer: an instruction becomes an ordered list of library labels.

A planner fixes the semantic order of a sequence ("walk forward, then squat, then wave twice" ->
``walk forward, squat, wave, wave``) and nothing else: which clip serves each label, where the seams go
and how the trajectories are blended are decided by the later stages. Keeping the plan to labels that
the library can actually serve means an impossible request fails here, with the nearest known labels,
instead of deep inside the search.

This module is the stage's front door: :func:`make_planner` (what ``--planner NAME`` builds),
:func:`plan_from_labels` (what ``--plan a,b,c`` does) and the public names of the modules that do the
work, re-exported so callers need one import:

- :mod:`skillmotion_composer.plan`: :class:`Plan`, :class:`PlanStep`, :class:`Planner` and :data:`PLAN_SCHEMA`;
- :mod:`skillmotion_composer.errors`: :class:`PlanningError`;
- :mod:`skillmotion_composer.vocabulary`: :class:`Vocabulary` and how a phrase resolves to a label;
- :mod:`skillmotion_composer.offline`: :class:`OfflinePlanner`, deterministic and needing no service, so CI and
  demos are reproducible;
- :mod:`skillmotion_composer.llm`: :class:`LlmPlanner`, which asks any OpenAI-compatible chat endpoint and
  validates its reply against the schema and the vocabulary, never falling back silently.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from skillmotion_composer.errors import PlanningError
from skillmotion_composer.llm import LlmPlanner, parse_plan_reply
from skillmotion_composer.offline import MAX_REPEAT, SEQUENCING_PHRASES, OfflinePlanner
from skillmotion_composer.plan import PLAN_SCHEMA, Plan, Planner, PlanStep
from skillmotion_composer.vocabulary import (
    AMBIGUITY_MARGIN,
    FILLER_WORDS,
    Vocabulary,
    require_vocabulary,
    resolve_phrase,
)

__all__ = [
    "AMBIGUITY_MARGIN",
    "FILLER_WORDS",
    "MAX_REPEAT",
    "PLAN_SCHEMA",
    "SEQUENCING_PHRASES",
    "LlmPlanner",
    "OfflinePlanner",
    "Plan",
    "PlanStep",
    "Planner",
    "PlanningError",
    "Vocabulary",
    "make_planner",
    "parse_plan_reply",
    "plan_from_labels",
]


def plan_from_labels(labels: Sequence[str], vocabulary: Vocabulary, *, fuzzy_cutoff: float = 0.75) -> Plan:
    """The ``--plan a,b,c`` path: the user names the steps, each resolved like a phrase.

    Exact and alias matches are reported as ``"given"``; a typo corrected by fuzzy matching stays
    ``"fuzzy"`` (with a warning), because the user should see that the plan is not what they typed.
    """
    require_vocabulary(vocabulary)
    if isinstance(labels, str):  # "a,b,c" as one string, not a sequence of characters
        labels = labels.split(",")
    items = [item.strip() for item in labels if item and item.strip()]
    if not items:
        raise PlanningError("empty plan: no labels given")
    steps, warnings = [], []
    for item in items:
        r = resolve_phrase(item, vocabulary, fuzzy_cutoff)
        if r.match == "fuzzy":
            warnings.append(f"{item!r} is not a label; read it as {r.label!r} (similarity {r.score:.2f})")
            step = PlanStep(label=r.label, phrase=item, match="fuzzy", score=r.score, alternatives=r.alternatives)
        else:
            step = PlanStep(label=r.label, phrase=item, match="given", score=1.0, alternatives=r.alternatives)
        steps.append(step)
        if r.warning and r.warning not in warnings:
            warnings.append(r.warning)
    return Plan(instruction=", ".join(items), steps=tuple(steps), planner="given", warnings=tuple(warnings))


def make_planner(name: str, **options: Any) -> Planner:
    """The planner a ``--planner NAME`` option asks for, with its constructor options."""
    planners: dict[str, type] = {"offline": OfflinePlanner, "llm": LlmPlanner}
    try:
        cls = planners[name]
    except KeyError:
        raise PlanningError(f"unknown planner {name!r}; choose one of: {', '.join(planners)}") from None
    try:
        return cls(**options)
    except TypeError as exc:
        raise PlanningError(f"invalid options for the {name} planner: {exc}") from None
