"""The bridge study (bench/studies/bridge_trial.py): which records it reruns, and the settings it may change."""

from __future__ import annotations

import json

import pytest
from bridge_trial import bridged, configured

from skillmotion_bench.long_horizon import bench_composer


def test_bridged_picks_choreo_episodes_with_a_reached_bridge_and_direct_switchings_results(tmp_path):
    def rec(variant, task, seed, decisions, success=True):
        return {"variant": variant, "task_id": task, "seed": seed, "success": success,
                "boundaries": [{"decision": d, "reached": r} for d, r in decisions]}

    rows = [rec("choreo", "a", 0, [("seam", True), ("bridge", True)]),
            rec("choreo", "b", 0, [("seam", True), ("bridge", False)]),  # the bridge was never reached
            rec("choreo", "c", 1, [("seam", True)]),
            rec("direct", "a", 0, [("direct", True)], success=False)]
    path = tmp_path / "records.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    picked, direct = bridged(path)
    assert [(r["task_id"], r["seed"]) for r in picked] == [("a", 0)] and direct == {("a", 0): False}
    assert [r["task_id"] for r in bridged(path, every=True)[0]] == ["a", "b", "c"]


def test_configured_changes_only_the_named_settings():
    base = bench_composer("choreo", "twist2")[0]
    cfg = configured(base, {"delta": 1e9, "stand_s": 2.0, "stretch": [1.5, 3]})
    assert (cfg.delta, cfg.bridge.stand_s, cfg.search.stretch) == (1e9, 2.0, (1.5, 3.0))
    assert configured(base, {}) == base and cfg.cost == base.cost
    with pytest.raises(ValueError, match="unknown field 'seam_s'"):
        configured(base, {"seam_s": 1.0})



@pytest.mark.slow
def test_the_benchmarks_episodes_take_a_change_of_settings(shared_motions, twist2_policy, tmp_path):
    """``skillmotion_bench.long_horizon.run_jobs(configure=...)`` composes with the changed settings: a walk into a
    squat is seamed by default and bridged with delta 0, each executed and recorded as the benchmark does."""
    from dataclasses import replace

    from skillmotion_bench import long_horizon as lh
    from skillmotion_io.ingest.admission import admit
    from skillmotion_io.ingest.convert_job import SourceFile, convert_file
    from skillmotion_io.library.store import Library
    from skillmotion_io.motion.standing import make_standing_asset

    lib = tmp_path / "lib.skm-lib"
    with Library(lib, mode="a") as store:
        for label, rel in (("walk", "gmt/motions/walk_stand.pkl"), ("squat", "gmt/motions/squat.pkl")):
            res = convert_file(SourceFile(path=shared_motions / rel, dataset="gmt", licence=None, explicit=True))
            store.add_many([a.replace(semantic=replace(a.semantic, label=label)) for a in res.assets])
        store.add(admit(make_standing_asset(), motion=True))
    job = lh.EpisodeJob(task_id="t", plan=("walk", "squat"), method="choreo", variant="choreo", library=str(lib))
    plain, bridged = lh.run_jobs([job])[0], lh.run_jobs([job], lambda cfg: replace(cfg, delta=0.0))[0]
    assert [b["decision"] for b in plain["boundaries"]] == ["seam"]
    assert [b["decision"] for b in bridged["boundaries"]] == ["bridge"]
