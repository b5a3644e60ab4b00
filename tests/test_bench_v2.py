"""The v2 benchmark protocol: perturbed, repeated, longer, multi-tracker runs; its statistics on hand-made cases."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
from test_bench import skillmotion, small_library  # noqa: F401  (the module-scoped benchmark library fixture)

from skillmotion_bench import protocol
from skillmotion_bench.long_horizon import EpisodeJob, check_records, load_records
from skillmotion_bench.robustness import hazard_prediction, task_fractions
from skillmotion_bench.stats import paired_fractions, wilcoxon_signed_rank
from skillmotion_bench.tasks import SEED, extended, generate
from skillmotion_io.core.errors import UsageError

LABELS = ["walk", "squat", "dance", "kick", "wave"]


def test_wilcoxon_signed_rank_on_hand_made_cases():
    # all five differences positive: only 1 of the 32 sign patterns is as extreme each way
    assert wilcoxon_signed_rank([1, 2, 3, 4, 5]) == {"n": 5, "w_plus": 15.0, "w_minus": 0.0, "p": 0.0625}
    # one small negative: W- = 2, patterns with W- <= 2 are {}, {1}, {2}: p = 2 * 3 / 256
    assert wilcoxon_signed_rank([1, -2, 3, 4, 5, 6, 7, 8])["p"] == pytest.approx(6 / 256)
    # ties share their mean rank (|0.5| x3 -> 2, |1| x3 -> 5); zeros are dropped
    w = wilcoxon_signed_rank([0.5, 0.5, -0.5, 1, 1, 1, 0, 0])
    assert (w["n"], w["w_plus"], w["w_minus"]) == (6, 19.0, 2.0) and w["p"] == pytest.approx(8 / 64)
    assert wilcoxon_signed_rank([0, 0])["p"] == 1.0 and wilcoxon_signed_rank([1, -1])["p"] == 1.0


def test_paired_fractions_and_hazard_prediction_on_hand_made_records():
    recs = [{"task_id": "a", "success": True}, {"task_id": "a", "success": False}, {"task_id": "a", "success": True},
            {"task_id": "b", "success": False}]
    assert task_fractions(recs) == {"a": pytest.approx(2 / 3), "b": 0.0}
    p = paired_fractions({"a": 1.0, "b": 2 / 3, "c": 0.0}, {"a": 0.0, "b": 2 / 3, "c": 1 / 3, "d": 1.0})
    assert (p["tasks"], p["ref_only"], p["other_only"]) == (3, 1, 1) and p["sign_test_p"] == 1.0
    b = lambda ok, reached=True: {"reached": reached, "success": ok}  # noqa: E731
    records = [{"plan": ["x", "y", "z"], "success": True, "boundaries": [b(True), b(True)], "progress": 1.0},
               {"plan": ["x", "y", "z"], "success": False, "boundaries": [b(False), b(False, reached=False)],
                "progress": 1 / 3},  # fell at its first switch
               {"plan": ["x", "y"], "success": True, "boundaries": [b(True)], "progress": 1.0},
               {"plan": ["x", "y"], "success": False, "boundaries": [b(True)], "progress": 0.5},  # fell inside y
               {"plan": ["x", "y"], "success": True, "boundaries": [b(True)], "progress": 1.0}]
    hp = hazard_prediction(records)
    assert hp["boundary_failure"]["k"] == 1 and hp["boundary_failure"]["n"] == 6  # the unreached one is not attempted
    assert hp["by_length"]["3"]["predicted"] == pytest.approx((5 / 6) ** 2)
    assert hp["by_length"]["2"]["predicted"] == pytest.approx(5 / 6)
    assert hp["by_length"]["2"]["measured"]["rate"] == pytest.approx(2 / 3)
    # skills attempted: 3 + 1 + 2 + (1 completed + the one fallen in) + 2 = 10, one failed inside
    assert (hp["skill_failure"]["k"], hp["skill_failure"]["n"]) == (1, 10)
    assert hp["by_length"]["2"]["predicted_with_skills"] == pytest.approx(5 / 6 * 0.9 ** 2)
    lo, hi = hp["by_length"]["3"]["predicted_ci95"]
    assert lo < (5 / 6) ** 2 < hi


def test_extended_tasks_at_longer_lengths_leave_the_others_unchanged():
    before = generate(LABELS, seed=SEED + 1, counts={2: 3, 3: 3, 5: 3, 8: 3}, prefix="ext")
    assert extended(LABELS, 3) == before  # the draw the extended reports were made with
    both = extended(LABELS, 3, [2, 16, 32])
    assert [t for t in both if len(t["plan"]) == 2] == [t for t in before if len(t["plan"]) == 2]
    long16 = [t for t in both if len(t["plan"]) == 16]
    assert len(long16) == 3 and long16 == extended(LABELS, 3, [16])
    assert [t["id"] for t in long16] == ["ext-16-000", "ext-16-001", "ext-16-002"]
    assert all(x != y for t in both for x, y in zip(t["plan"], t["plan"][1:]))


def _args(**kw) -> argparse.Namespace:
    base = dict(tracker="twist2", seed=0, seeds=None, perturb="nominal", budget="full", limit=0, lengths=None,
                extended=0)
    return argparse.Namespace(**{**base, **kw})


def test_protocol_options_resolve_and_bad_ones_are_usage_errors():
    nominal = protocol.from_args(_args())
    assert nominal.suffix == "" and nominal.seeds == (0,) and nominal.joint_noise_rad == 0.0
    small = protocol.from_args(_args(budget="small", perturb="sim2real"))
    assert (small.limit, small.seeds, small.joint_noise_rad) == (3, (0, 1, 2), 0.02)
    assert small.suffix == "_sim2real_x3_small"
    tasks = [{"id": f"t{L}{i}", "plan": ["a", "b"] * (L // 2) + ["a"] * (L % 2)} for L in (2, 3, 5, 8) for i in range(5)]
    assert len(small.select(tasks, LABELS)) == 12
    two = protocol.from_args(_args(tracker="twist2,holosoma-wbt-ppo", lengths="3,2", seeds=2, seed=4))
    assert two.trackers == ("twist2", "holosoma-wbt-ppo") and two.lengths == (2, 3) and two.seeds == (4, 5)
    for bad in (dict(perturb="storm"), dict(tracker="nope"), dict(lengths="2,x"), dict(lengths="1"), dict(seeds=-1)):
        with pytest.raises(UsageError):
            protocol.from_args(_args(**bad))
    # the seed an episode runs with: the same for every method of a (task, seed), different across seeds
    job = lambda **kw: EpisodeJob(task_id="lh-2-000", plan=("a", "b"), method="direct", variant="direct",  # noqa: E731
                                  library="x", **kw)
    assert job(seed=0).episode_seed == 0 and job(seed=0).key == "direct|lh-2-000|twist2|0"  # nominal as before
    s0 = job(seed=0, perturb="push", joint_noise_rad=0.02)
    assert s0.key == "direct|lh-2-000|twist2|0|push|n0.02"
    assert s0.episode_seed != job(seed=1, perturb="push", joint_noise_rad=0.02).episode_seed
    choreo = EpisodeJob(task_id="lh-2-000", plan=("a", "b"), method="choreo", variant="choreo", library="x", seed=0,
                        perturb="push", joint_noise_rad=0.02)
    assert choreo.episode_seed == s0.episode_seed


@pytest.mark.slow
def test_perturbed_repeated_two_tracker_run_end_to_end_and_resume(small_library, tmp_path):  # noqa: F811
    out, results, manifest = tmp_path / "out", tmp_path / "results", tmp_path / "manifest.json"
    cmd = ("bench", "long-horizon", "--library", str(small_library), "--manifest", str(manifest), "--lengths", "2",
           "--limit", "1", "--seeds", "2", "--perturb", "sim2real", "--tracker", "twist2,holosoma-wbt-ppo",
           "--out", str(out), "--results", str(results), "--workers", "2", "--json")
    res = skillmotion(*cmd)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)["long-horizon"]
    name = "long_horizon_sim2real_x2_twist2_holosoma_wbt_ppo"
    assert doc["report"].endswith(f"{name}.md")
    records = load_records(out / name / "records.jsonl")
    assert len(records) == 1 * 5 * 2 * 2 and len({r["key"] for r in records}) == 20
    task = [t for t in json.loads(manifest.read_text())["tasks"] if len(t["plan"]) == 2][:1]
    methods = list(doc["summary"]["table"])
    assert not check_records(records, methods, task, trackers=["twist2", "holosoma-wbt-ppo"], seeds=[0, 1])
    assert check_records(records[1:], methods, task, trackers=["twist2", "holosoma-wbt-ppo"], seeds=[0, 1])
    for seed in (0, 1):  # every method and tracker of the task met the same draw
        assert len({r["episode_seed"] for r in records if r["seed"] == seed}) == 1
    assert len({r["episode_seed"] for r in records}) == 2
    for r in records:
        assert r["perturb"] == "sim2real" and r["joint_noise_rad"] == 0.02 and 0.0 <= r["progress"] <= 1.0
        if not r.get("error"):
            assert r["boundaries"][0]["reached"] and r["boundaries"][0]["safety"]["steps"] > 0
            assert r["progress"] == (1.0 if r["success"] else r["progress"])
    table = doc["summary"]["table"]
    assert table["choreo"]["sr"]["n"] == 2 and table["choreo"]["seeds"] == [0, 1]
    assert set(doc["summary"]["trackers"]) == {"holosoma-wbt-ppo"}
    assert doc["summary"]["trackers"]["holosoma-wbt-ppo"]["table"]["direct"]["sr"]["n"] == 2
    assert "wilcoxon_p" in doc["summary"]["paired"]["direct"]
    assert doc["meta"]["perturb"] == "sim2real" and doc["meta"]["seeds"] == [0, 1]
    md = (results / f"{name}.md").read_text()
    for heading in ("## Progress and hardware safety at the boundaries", "## Hazard-predicted success",
                    "## Tracker holosoma-wbt-ppo", "Wilcoxon p", "sim2real (latency, push, noise and dynamics"):
        assert heading in md
    again = skillmotion(*cmd)  # resumable: every episode is recorded, none runs again
    assert again.returncode == 0 and len(load_records(out / name / "records.jsonl")) == 20


@pytest.mark.slow
def test_extended_longer_plans_report_the_hazard_prediction(small_library, tmp_path):  # noqa: F811
    out, results, manifest = tmp_path / "out", tmp_path / "results", tmp_path / "manifest.json"
    res = skillmotion("bench", "long-horizon", "--library", str(small_library), "--manifest", str(manifest),
                      "--lengths", "4", "--extended", "1", "--perturb", "push", "--out", str(out), "--results",
                      str(results), "--workers", "2", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)["long-horizon"]
    assert doc["meta"]["tasks"] == 1 and doc["meta"]["boundaries"] == 3  # no manifest task has 4 actions
    records = load_records(out / "long_horizon_push" / "records.jsonl")
    assert {r["task_id"] for r in records} == {"ext-4-000"} and len(records) == 5
    for row in doc["summary"]["table"].values():
        c = row["hazard_prediction"]["by_length"]["4"]
        h = row["hazard_prediction"]["boundary_failure"]["rate"]
        assert c["predicted"] == pytest.approx((1 - h) ** 3) and c["measured"]["n"] == 1
    assert "L=4 measured / predicted" in (results / "long_horizon_push.md").read_text()


@pytest.mark.slow
def test_unknown_profile_in_the_benchmark_is_a_usage_error(tmp_path):
    res = skillmotion("bench", "long-horizon", "--perturb", "storm", "--out", str(tmp_path))
    assert res.returncode == 2 and "unknown perturbation profile 'storm'" in res.stderr
    assert not (tmp_path / "library.skm-lib").exists()  # refused before any work
    assert Path(tmp_path).exists()
