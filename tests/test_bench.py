"""Reduced versions of the CHOREO paper's protocols, end to end through ``skillmotion bench``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from skillmotion_bench.long_horizon import check_records, load_records, summarise
from skillmotion_bench.stats import sign_test, wilson
from skillmotion_bench.tasks import COUNTS, generate

CLIPS = ("twist2/example_motions/0807_yanjie_walk_008.pkl", "gmt/motions/squat.pkl", "gmt/motions/dance_waltz.pkl")


def skillmotion(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", *args], capture_output=True, text=True)


def test_wilson_interval_and_sign_test_against_known_values():
    lo, hi = wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    assert wilson(0, 5)[0] == 0.0 and wilson(5, 5)[1] == 1.0
    assert sign_test(7, 0) == pytest.approx(2 / 128)  # the calibration's adaptive vs direct: p ~ 0.016
    assert sign_test(3, 1) == pytest.approx(0.625)


def test_manifest_generation_is_seeded_and_has_the_papers_shape():
    labels = ["walk", "squat", "dance", "kick", "wave"]
    a, b = generate(labels), generate(labels)
    assert a == b
    assert [len(t["plan"]) for t in a].count(8) == COUNTS[8] and len(a) == sum(COUNTS.values()) == 130
    assert sum(len(t["plan"]) - 1 for t in a) == 552
    assert all(x != y for t in a for x, y in zip(t["plan"], t["plan"][1:]))  # every boundary switches skill
    assert generate(labels, seed=1) != a


@pytest.fixture(scope="module")
def small_library(shared_motions, twist2_policy, tmp_path_factory) -> Path:
    lib = tmp_path_factory.mktemp("benchlib") / "lib.skm-lib"
    assert skillmotion("convert", *(str(shared_motions / c) for c in CLIPS), "-o", str(lib), "--segment").returncode == 0
    assert skillmotion("library", "add-standing", str(lib)).returncode == 0
    return lib


@pytest.mark.slow
def test_reduced_long_horizon_protocol_end_to_end(small_library, tmp_path):
    out, results, manifest = tmp_path / "out", tmp_path / "results", tmp_path / "manifest.json"
    res = skillmotion("bench", "long-horizon", "--library", str(small_library), "--manifest", str(manifest),
                      "--lengths", "2,3", "--limit", "1", "--out", str(out), "--results", str(results),
                      "--workers", "2", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)["long-horizon"]
    assert doc["meta"]["tasks"] == 2 and doc["meta"]["boundaries"] == 3
    tasks = json.loads(manifest.read_text())["tasks"]
    assert len(tasks) == 130 and json.loads(manifest.read_text())["seed"] == 20260726
    records = load_records(out / "long_horizon" / "records.jsonl")
    assert len(records) == 2 * 5  # one per (method, task)
    chosen = [t for t in tasks if len(t["plan"]) in (2, 3)]
    chosen = [next(t for t in chosen if len(t["plan"]) == L) for L in (2, 3)]
    methods = list(doc["summary"]["table"])
    assert not check_records(records, methods, chosen)
    for r in records:
        assert r["seed"] == 0 and r["tracker"] == "twist2" and len(r["boundaries"]) == len(r["plan"]) - 1
        assert r.get("composed_sha256") or r.get("error")
    assert set(methods) == {"direct", "hermite", "stand-bridge", "motion-matching", "choreo"}
    table = doc["summary"]["table"]
    assert table["direct"]["delta_q"] > table["choreo"]["delta_q"]  # executed seams: direct jumps, CHOREO blends
    main_table = (results / "long_horizon.md").read_text().split("\n## ")[0]  # before the v2 sections
    assert [line.startswith("| choreo |") for line in main_table.splitlines()].count(True) == 1
    assert (results / "long_horizon_success_by_length.png").stat().st_size > 5000
    md = (results / "long_horizon.md").read_text()
    assert "paper (GMT)" in md and "75.0/61.5/58.3/14.6 %" in md and "SR 95.4 % (124/130)" in md
    # resumable: a second run finds every episode recorded and runs none
    again = skillmotion("bench", "long-horizon", "--library", str(small_library), "--manifest", str(manifest),
                        "--lengths", "2,3", "--limit", "1", "--out", str(out), "--results", str(results), "--json")
    assert again.returncode == 0 and len(load_records(out / "long_horizon" / "records.jsonl")) == 10


def test_record_checks_catch_duplicates_and_missing_episodes():
    tasks = [{"id": "t1", "plan": ["a", "b"]}, {"id": "t2", "plan": ["a", "b"]}]
    rec = {"variant": "choreo", "task_id": "t1", "plan": ["a", "b"], "success": True, "fell": False, "boundaries": []}
    problems = check_records([rec, dict(rec)], ["choreo"], tasks)
    assert any("t1: 2 records" in p for p in problems) and any("t2: 0 records" in p for p in problems)
    summary = summarise([rec], ["choreo"])
    assert summary["table"]["choreo"]["sr"]["k"] == 1


@pytest.mark.slow
def test_reduced_tracker_and_source_tables(small_library, tmp_path):
    res = skillmotion("bench", "trackers", "--library", str(small_library), "--subset", "2", "--out",
                      str(tmp_path / "o"), "--results", str(tmp_path / "r"), "--workers", "2", "--json")
    assert res.returncode == 0, res.stderr
    rows = {r["tracker"]: r for r in json.loads(res.stdout)["trackers"]["rows"]}
    assert rows["kinematic"]["success"]["k"] == 2 and rows["twist2"]["success"]["n"] == 2
    assert "holosoma-wbt-ppo" in rows and "pd" in rows
    md = (tmp_path / "r" / "trackers.md").read_text()
    assert "| TWIST2: 26/30 |" in md and "OpenTrack 14/30" in md and "n/a" not in md
    res = skillmotion("bench", "sources", "--library", str(small_library), "--subset", "2", "--out",
                      str(tmp_path / "o"), "--results", str(tmp_path / "r"), "--workers", "1", "--json")
    assert res.returncode == 0, res.stderr
    rows = {r["source"]: r for r in json.loads(res.stdout)["sources"]["rows"]}
    assert rows["motion_library"]["imported"] >= 3 and rows["motion_library"]["executed"]["n"] == 2
    assert rows["rl_policy"]["imported"] == 0
    md = (tmp_path / "r" / "sources.md").read_text()
    assert "execution 253/256 = 98.8 %" in md and "| total |" in md and "n/a" not in md


def test_paper_figures_load_and_give_every_table_its_column():
    from skillmotion_bench import paper

    doc = paper.figures()
    assert doc["citation"] == "the CHOREO paper" and doc["tracker"] == "GMT"
    for table in ("long_horizon", "ablation", "trackers", "sources"):
        assert "GMT" in paper.note(table) and doc[table]["rows"]
    for method in ("direct", "hermite", "stand-bridge", "motion-matching", "choreo"):
        assert "switch" in paper.sequence_cell("long_horizon", method)
    for variant in ("choreo", "no-continuity", "no-compatibility", "no-bridge-validation"):
        assert "SR L=5/8" in paper.sequence_cell("ablation", variant)
    assert paper.sequence_cell("ablation", "choreo+verify") == "not in the paper"
    assert paper.tracker_cell("twist2") == "TWIST2: 26/30" and paper.tracker_cell("pd") == "not in the paper"
    assert paper.source_cell("generative").startswith("diffusion")


def test_unvalidated_composition_is_returned_with_its_findings_and_bounds_recorded(wave, walk, monkeypatch):
    """The ablation's no-validation path: an invalid composed reference is executed, not refused, and the
    broken bounds are recorded; every other caller keeps the refusal."""
    from dataclasses import replace

    import skillmotion_composer.api as api
    from skillmotion_bench import bounds
    from skillmotion_bench.long_horizon import bench_config
    from skillmotion_composer.clip import Clip
    from skillmotion_composer.errors import CompositionError
    from skillmotion_composer.library_source import SkillSource
    from skillmotion_io.ingest.admission import admit
    from skillmotion_io.motion.standing import make_standing_asset

    src = SkillSource(clips={"wave": [Clip(admit(wave))], "walk": [Clip(admit(walk))]},
                      standing=Clip(admit(make_standing_asset(level=False))), embodiment="unitree_g1_29dof",
                      entries=[], other_embodiments={})
    real_validate = api.validate_asset

    def invalid(asset):
        report = real_validate(asset)
        report.add("SKM107", "trajectory", "planted for the test")
        return report

    monkeypatch.setattr(api, "validate_asset", invalid)
    cfg = bench_config("no-bridge-validation")
    with pytest.raises(CompositionError):
        api.compose_labels(["wave", "walk"], src, config=cfg)
    composed = api.compose_labels(["wave", "walk"], src, config=cfg, validate=False)
    assert [f.code for f in composed.findings] == ["SKM107"]
    # a seam pushed past a joint stop is a broken transition bound
    q = composed.asset.trajectory.joint_pos.copy()
    seg = next(s for s in composed.asset.semantic.provenance.composition.segments if s.kind != "skill")
    q[(seg.start_frame + seg.end_frame) // 2, 0] += 3.0
    pushed = replace(composed, asset=composed.asset.replace(
        trajectory=composed.asset.trajectory.with_arrays(joint_pos=q.astype(composed.asset.trajectory.joint_pos.dtype))))
    bb = bounds.broken_bounds(pushed, cfg, "unitree_g1_29dof")
    assert "asset SKM107" in bb["broken"] and "joint limit" in bb["broken"] and bb["transitions"]
    recs = [{"variant": "no-bridge-validation", "broken_bounds": bb},
            {"variant": "no-bridge-validation", "broken_bounds": {"broken": [], "transitions": []}},
            {"variant": "choreo"}]
    summary = bounds.summarise(recs)
    assert set(summary) == {"no-bridge-validation"} and summary["no-bridge-validation"]["broken"] == 1
    assert bounds.cells(summary)["no-bridge-validation"].startswith("1/2 references (")


@pytest.mark.slow
def test_reduced_ablation_executes_the_unvalidated_variant(small_library, tmp_path):
    out, results, manifest = tmp_path / "out", tmp_path / "results", tmp_path / "manifest.json"
    res = skillmotion("bench", "ablation", "--library", str(small_library), "--manifest", str(manifest),
                      "--lengths", "2", "--limit", "1", "--out", str(out), "--results", str(results),
                      "--workers", "2", "--json")
    assert res.returncode == 0, res.stderr
    records = load_records(out / "ablation" / "records.jsonl")
    unvalidated = [r for r in records if r["variant"] == "no-bridge-validation"]
    assert len(unvalidated) == 1 and not unvalidated[0].get("error")
    assert set(unvalidated[0]["broken_bounds"]) == {"asset_codes", "transitions", "broken"}
    assert all("broken_bounds" not in r for r in records if r["variant"] != "no-bridge-validation")
    md = (results / "ablation.md").read_text()
    assert "references breaking a bound" in md and ("| 0/1 references |" in md or "1/1 references" in md)
    assert "SR L=5/8: 88.9/95.8 %" in md


def test_fixed_asset_draw_is_seeded_per_task():
    from skillmotion_bench.fixed_assets import draw

    tasks = [{"id": "t1", "plan": ["walk", "squat", "walk"]}, {"id": "t2", "plan": ["squat", "walk"]}]
    served = {"walk": ["w3", "w1", "w2"], "squat": ["s1", "s2"]}
    a, b = draw(tasks, served), draw(list(reversed(tasks)), served)
    assert a == list(reversed(b))  # each task's draw depends on its id, not on its place
    assert a[0]["assets"][0] == a[0]["assets"][2] and all(x in ("w1", "w2", "w3") for x in a[0]["assets"][::2])


@pytest.mark.slow
def test_reduced_fixed_asset_protocol_composes_the_same_assets_with_every_method(small_library, tmp_path):
    out, results, manifest = tmp_path / "out", tmp_path / "results", tmp_path / "manifest.json"
    v2 = tmp_path / "manifest_v2.json"
    common = ["--library", str(small_library), "--manifest", str(manifest), "--manifest-v2", str(v2),
              "--lengths", "2,3", "--limit", "1", "--out", str(out), "--results", str(results), "--workers", "2"]
    res = skillmotion("bench", "long-horizon", "--assets", "fixed", *common, "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(v2.read_text())
    assert doc["version"] == 2 and all(len(t["assets"]) == len(t["plan"]) for t in doc["tasks"])
    records = load_records(out / "long_horizon_fixed" / "records.jsonl")
    assert len(records) == 2 * 5 and all(r["key"].endswith("|fixed") for r in records)
    fixed = {t["id"]: t["assets"] for t in doc["tasks"]}
    for r in records:
        assert r["fixed_assets"] == fixed[r["task_id"]] and not r.get("error")
        used = set(r["assets"]) - {"standing"} - {a for a in r["assets"] if "stand" in a}
        assert used <= set(fixed[r["task_id"]])  # every method composed only the drawn assets
    md = (results / "long_horizon_fixed.md").read_text()
    assert "fixed-asset protocol" in md and "paper (GMT)" in md
    again = skillmotion("bench", "long-horizon", "--assets", "fixed", *common, "--json")
    assert again.returncode == 0 and len(load_records(out / "long_horizon_fixed" / "records.jsonl")) == 10
    assert json.loads(v2.read_text()) == doc  # the manifest is reused, not redrawn


@pytest.mark.slow
def test_ungated_runs_its_executed_rows_under_a_perturbation_profile_over_trial_seeds(small_library, tmp_path):
    out, results = tmp_path / "out", tmp_path / "results"
    res = skillmotion("bench", "ungated", "--library", str(small_library), "--limit", "1", "--perturb", "sim2real",
                      "--seeds", "2", "--seed", "4", "--methods", "direct,choreo", "--workers", "2", "--out", str(out),
                      "--results", str(results), "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)["ungated"]
    assert doc["meta"]["perturb"] == "sim2real" and doc["meta"]["seeds"] == [4, 5]
    assert doc["meta"]["joint_noise_rad"] == 0.02 and not doc["meta"]["record_problems"]
    records = load_records(out / "ungated_sim2real_x2" / "records.jsonl")
    assert sorted((r["variant"], r["seed"]) for r in records) == [("choreo", 4), ("choreo", 5), ("direct", 4),
                                                                  ("direct", 5)]
    assert {r["perturb"] for r in records} == {"sim2real"}
    by_seed = {s: {r["episode_seed"] for r in records if r["seed"] == s} for s in (4, 5)}
    assert all(len(v) == 1 for v in by_seed.values()) and by_seed[4] != by_seed[5]  # one draw per seed, shared
    assert set(doc["summary"]["table"]) == {"direct", "choreo"}
    md = (results / "ungated_sim2real_x2.md").read_text()
    assert "Perturbation: sim2real" in md and "2 trial seed(s) (4, 5)" in md


def test_ungated_refuses_a_row_it_does_not_execute(small_library, tmp_path):
    res = skillmotion("bench", "ungated", "--library", str(small_library), "--methods", "hermite",
                      "--out", str(tmp_path / "out"), "--results", str(tmp_path / "results"))
    assert res.returncode == 2 and "--methods" in res.stderr and "hermite" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "results").exists()
