"""The planner's modules: plans round-trip through their dict form, and the facade re-exports them."""

from __future__ import annotations

import json

import skillmotion_composer.planner as facade
from skillmotion_composer import errors, llm, offline, plan, vocabulary
from skillmotion_composer.planner import OfflinePlanner, Vocabulary, plan_from_labels


def test_plan_round_trips_through_its_dict():
    vocab = Vocabulary.from_entries([("walk", ()), ("walk forward", ()), ("wave", ("hello",)), ("squat", ())])
    for p in (OfflinePlanner().plan("walk forwrd, then say hello twice, then squat", vocab),
              plan_from_labels("wave,sqaut", vocab)):
        doc = json.loads(json.dumps(p.to_dict()))
        assert plan.Plan.from_dict(doc) == p
        assert plan.Plan.from_dict(doc).to_dict() == p.to_dict()


def test_facade_names_are_the_modules_objects():
    assert facade.Plan is plan.Plan and facade.PlanStep is plan.PlanStep
    assert facade.PlanningError is errors.PlanningError and facade.PLAN_SCHEMA is plan.PLAN_SCHEMA
    assert facade.Vocabulary is vocabulary.Vocabulary
    assert facade.OfflinePlanner is offline.OfflinePlanner
    assert facade.LlmPlanner is llm.LlmPlanner and facade.parse_plan_reply is llm.parse_plan_reply
    for name in facade.__all__:
        assert hasattr(facade, name), name
