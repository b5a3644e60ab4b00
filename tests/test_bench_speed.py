"""``skillmotion bench speed``: one JSON object with the runner, compose and gate parts.

Only the shape and the gate's equality are asserted (speed figures are measurements, not tests).
"""

from __future__ import annotations

import json

import pytest

from skillmotion.cli import main


@pytest.mark.slow
def test_bench_speed_prints_one_json_object_and_the_batched_gate_matches(shared_motions, twist2_policy, capsys):
    assert main(["bench", "speed", "--quick", "--parts", "gate", "--motions", str(shared_motions), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"runner", "compose", "gate", "environment", "library_sha256"}
    assert out["environment"]["packages"]["mujoco"] and out["environment"]["cores"] >= 1
    assert out["runner"]["bare_us_per_step"] is None and "missing" in out["runner"]
    assert out["compose"]["ms_8_skills_500_assets_incl_load"] is None
    gate = out["gate"]
    assert gate["assets"] >= 1 and gate["s"] > 0 and gate["speedup_vs_sequential"] > 0
    assert gate["same_evidence"] is True


def test_bench_speed_rejects_an_unknown_part(capsys):
    assert main(["bench", "speed", "--parts", "runner,nonsense", "--json"]) != 0
    assert "nonsense" in capsys.readouterr().err
