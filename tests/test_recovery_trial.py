"""Which episodes the recovery studies replay (bench/studies/recovery_trial.py: cases): falls first, then completed
ones, of the plain CHOREO rows only, filtered by a task glob or by name."""

from __future__ import annotations

import json

from recovery_trial import cases


def test_cases_pick_plain_falls_then_completed_by_task_glob_and_name(tmp_path):
    rows = []
    for task in ("lh-2-000", "lh-2-001", "ext-16-000"):
        for seed, ok in ((0, False), (1, True)):
            for variant in ("choreo", "recovery"):
                rows.append({"task_id": task, "plan": ["walk", "squat"], "seed": seed, "variant": variant,
                             "success": ok, "fall_time": None if ok else 2.5, "perturb": "sim2real"})
    rows.append({"task_id": "lh-2-002", "plan": ["walk"], "seed": 0, "variant": "choreo", "error": "SKM803 x"})
    path = tmp_path / "records.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    every = cases(path, None, 10)
    assert [(c["task_id"], c["plain_success"]) for c in every] == [
        ("lh-2-000", False), ("lh-2-001", False), ("ext-16-000", False),
        ("lh-2-000", True), ("lh-2-001", True), ("ext-16-000", True)]
    assert every[0]["plain_fall_time"] == 2.5 and every[0]["joint_noise_rad"] == 0.0
    manifest = cases(path, 1, 1, tasks="lh-*")
    assert [(c["task_id"], c["seed"]) for c in manifest] == [("lh-2-000", 0), ("lh-2-000", 1)]
    named = cases(path, None, 10, frozenset({"ext-16-000:1"}))
    assert [(c["task_id"], c["seed"], c["plain_success"]) for c in named] == [("ext-16-000", 1, True)]
