"""The wide schedule grammar, rollout plans, and the benchmark library builder end to end (tiny, real gate)."""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import replace

import pytest

from skillmotion_io.core.errors import UsageError
from skillmotion_sources.rl_policy.schedule import describe, kind_of
from skillmotion_sources.rl_policy.schedule_grammar import KINDS, draw, kind_at
from skillmotion_sources.rl_policy.schedule_plan import RolloutPlan

# what the labelling rule must say of each kind's schedules (sides and speed words vary by draw)
EXPECTED = {
    "walk": {"walk forward slow", "walk forward", "walk forward fast"},
    "backward": {"walk backward slow", "walk backward"},
    "side_step": {"side step left", "side step right"},
    "turn_in_place": {"turn left", "turn right"},
    "turn_while_walking": {"turn left while walking", "turn right while walking",
                           "turn left while walking backward", "turn right while walking backward"},
    "curve": {"turn left while walking", "turn right while walking"},
    "walk_into_turn": {"walk forward into turn left", "walk forward into turn right"},
    "diagonal": {f"walk diagonally {f} {s}" for f in ("forward", "backward") for s in ("left", "right")},
}
SPEED_LABELS = ("walk forward slow", "walk forward", "walk forward fast")
TWO_SPEEDS = {f"{a} into {b}" for a in SPEED_LABELS for b in SPEED_LABELS if a != b}


def test_the_grammar_is_deterministic_and_prefix_stable():
    small, large = RolloutPlan("wide", count=30, seed=7).specs(), RolloutPlan("wide", count=120, seed=7).specs()
    assert small == large[:30] == RolloutPlan("wide", count=30, seed=7).specs()
    other = RolloutPlan("wide", count=30, seed=8).specs()
    assert [s.schedule for s in other] != [s.schedule for s in small]
    assert len({s.name for s in large}) == 120 and len({s.seed for s in large}) == 120
    assert small[5].name == "wide-s7-00005-turn-while-walking"


def test_every_kind_is_drawn_with_the_labels_it_implies():
    seen: dict[str, Counter] = {k: Counter() for k in KINDS}
    for i in range(400):
        kind, schedule, _ = draw(3, i)
        assert kind == kind_at(i)
        label, aliases, tags = describe(schedule)
        seen[kind][label] += 1
        moving = [p for p in schedule.pieces if p.moving]
        if kind in EXPECTED:
            assert label in EXPECTED[kind], (kind, label)
        elif kind == "speed_change":
            assert label in TWO_SPEEDS and len(moving) == 2
        elif kind == "stop_and_go":
            assert "stops_midway" in tags and "stop and go" in aliases
            assert [p.moving for p in schedule.pieces] == [True, False, True]
            assert label in TWO_SPEEDS | set(SPEED_LABELS)
        if kind == "curve":
            assert kind_of(moving[0]) == "turn_while_walking" and abs(moving[0].yaw_rate) < 0.5
            assert moving[0].duration_s >= 4.0
        if kind != "stop_and_go":
            assert "stops_midway" not in tags
        if schedule.stand_start_s > 0:
            assert "starts_standing" in tags
    assert all(sum(c.values()) == 40 for c in seen.values())
    for kind in ("walk", "backward", "side_step", "turn_in_place", "curve", "walk_into_turn"):
        assert set(seen[kind]) == EXPECTED[kind] - {lab for lab in EXPECTED[kind] if "backward" in lab
                                                   and kind != "backward"}, kind  # both sides, every speed word


def test_a_pause_between_moves_keeps_the_label_and_adds_the_tag():
    from skillmotion_sources.rl_policy.schedule import Command, CommandSchedule

    go_stop_go = CommandSchedule.of(Command(2, vx=0.5), Command(1.0), Command(2, vx=0.5), stand_start_s=1)
    label, aliases, tags = describe(go_stop_go)
    assert label == "walk forward" and "stops_midway" in tags and "stop and go" in aliases
    straight = describe(CommandSchedule.of(Command(2, vx=0.5), stand_start_s=1, stand_end_s=1))
    assert "stops_midway" not in straight[2] and "stop and go" not in straight[1]


def test_plan_arguments_are_checked():
    with pytest.raises(UsageError, match="unknown rollout plan"):
        RolloutPlan("narrow")
    with pytest.raises(UsageError, match="count"):
        RolloutPlan("wide", count=0)
    plan = RolloutPlan("wide", count=3, seed=2)
    assert RolloutPlan.from_dict(plan.to_dict()) == plan


def test_a_plan_written_as_a_set_file_reads_back(tmp_path):
    from skillmotion_sources.rl_policy.rollout_set import load_rollout_set

    plan = RolloutPlan("wide", count=12, seed=1)
    path = tmp_path / "wide.json"
    path.write_text(json.dumps(plan.to_set_document()))
    assert load_rollout_set(path).rollouts == plan.rollout_set().rollouts


# ---------------------------------------------------------------------------- the builder, end to end
@pytest.fixture
def tiny(shared_motions, twist2_policy):
    from skillmotion_bench.library_build import Scale

    clip = shared_motions / "gmt" / "motions" / "squat.pkl"
    return Scale("tiny", motion_files=None, fixed_set=False, rollouts=3, per_label=2, gen_labels=("squat",)), clip


@pytest.mark.slow
def test_a_tiny_build_end_to_end_resumes_and_counts_right(tiny, tmp_path):
    from skillmotion_bench.library_build import build_library
    from skillmotion_io.library.store import Library

    scale, clip = tiny
    out = tmp_path / "build"
    calls = []

    def killed_after_the_clip() -> None:
        calls.append(1)
        if len(calls) == 2:  # the clip is committed; the first rollout is not (commits come in batches)
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build_library(replace(scale, rollouts=2), out, [clip], workers=1, on_job=killed_after_the_clip)
    lib = out / "library.skm-lib"
    with Library(lib) as library:
        first = {i: library.entry(i).metadata for i in library.ids()}
    kinds_first = Counter(m["semantic"]["provenance"]["source_kind"] for m in first.values())
    assert kinds_first["motion_library"] >= 1 and set(kinds_first) == {"motion_library", "synthetic"}

    summary = build_library(replace(scale, rollouts=2), out, [clip], workers=1)
    st = summary["stages"]
    assert st["motions"]["jobs"] == 0 and st["motions"]["skipped"] == 1  # the clip is not converted again
    assert st["standing"]["jobs"] == 0 and st["rollouts_wide"]["jobs"] == 2 and st["generative"]["jobs"] == 2

    summary = build_library(scale, out, [clip], workers=1)  # a larger plan: only its new rollout runs
    st = summary["stages"]
    assert (st["motions"]["jobs"], st["standing"]["jobs"], st["rollouts_wide"]["jobs"],
            st["generative"]["jobs"]) == (0, 0, 1, 0)
    assert st["rollouts_wide"]["skipped"] == 2 and st["generative"]["skipped"] == 2

    with Library(lib) as library:
        entries = {i: library.entry(i) for i in library.ids()}
    for i, meta in first.items():
        assert entries[i].metadata == meta  # resuming never rewrote what was built
    kinds = Counter(e.metadata["semantic"]["provenance"]["source_kind"] for e in entries.values())
    usable = Counter(e.metadata["semantic"]["provenance"]["source_kind"] for e in entries.values()
                     if e.status in ("admitted", "repaired"))
    by = summary["assets"]["by_source"]
    assert {k: v["total"] for k, v in by.items()} == dict(kinds)
    assert {k: v["admitted"] for k, v in by.items() if v["admitted"]} == dict(usable)
    assert kinds["rl_policy"] == 3 and kinds["generative"] == 2 and kinds["synthetic"] == 1
    assert summary["assets"]["admitted"] == sum(usable.values())
    assert summary["assets"]["rejected"] == len(entries) - sum(usable.values())
    plan_ids = {f"rl/holosoma-loco/{s.name}" for s in RolloutPlan("wide", count=3).specs()}
    assert {i for i in entries if i.startswith("rl/")} == plan_ids
    assert all(any(e.check == "physical_trackability" for e in _evidence(lib, i))
               for i, e in entries.items() if e.status in ("admitted", "repaired")
               and e.metadata["semantic"]["provenance"]["source_kind"] != "synthetic")
    m = summary["manifest"]
    assert not m["served"] and "walk forward fast into walk forward slow" in m["missing"]  # no fixed LOCO set here
    assert json.loads((out / "library_build.json").read_text()) == summary
    assert st["rollouts_wide"]["cpu_seconds"] > 0.5  # one rollout and its gate: simulated, not skipped


def _evidence(lib, asset_id):
    from skillmotion_io.library.store import Library

    with Library(lib) as library:
        return library.get(asset_id).execution.admission.evidence


@pytest.mark.slow
def test_rollout_command_lists_a_plan_and_refuses_a_set_beside_it(tmp_path):
    import subprocess
    import sys

    def rollout(*args):
        return subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", "rollout", "-o",
                               str(tmp_path / "lib.skm-lib"), *args], capture_output=True, text=True)

    res = rollout("--plan", "wide", "--count", "12", "--seed", "4", "--list", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert [r["name"] for r in doc["rollouts"]] == [s.name for s in RolloutPlan("wide", 12, 4).specs()]
    assert doc["rollouts"][8]["commands"] == RolloutPlan("wide", 12, 4).specs()[8].schedule.to_list()
    res = rollout("--plan", "wide", "--set", str(tmp_path / "x.json"), "--list")
    assert res.returncode == 2 and "not both" in res.stderr and "Traceback" not in res.stderr


def test_the_paper_estimate_scales_each_stage_by_its_own_seconds_per_job():
    from skillmotion_bench.library_build import paper_estimate_s

    stages = {"motions": {"jobs": 8, "seconds": 24.0}, "standing": {"jobs": 1, "seconds": 0.1},
              "rollouts_fixed": {"jobs": 10, "seconds": 10.0}, "rollouts_wide": {"jobs": 30, "seconds": 70.0},
              "generative": {"jobs": 36, "seconds": 9.0}}
    jobs = {"motions": 150, "rollouts": 1000, "generative": 1800}
    assert paper_estimate_s(stages, jobs) == 150 * 3.0 + 1000 * 2.0 + 1800 * 0.25
    for stage in stages.values():
        stage["cpu_seconds"] = 2 * stage["seconds"]
    assert paper_estimate_s(stages, jobs, "cpu_seconds") == 2 * (150 * 3.0 + 1000 * 2.0 + 1800 * 0.25)
    stages["generative"]["jobs"] = 0  # a resumed run that sampled nothing cannot estimate
    assert paper_estimate_s(stages, jobs) is None
