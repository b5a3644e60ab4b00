"""Robustness evidence (SPEC.md 7.2): written by ``library check-tracking --conditions``, validated, and read by
the composer only for the conditions it composes for."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest

from skillmotion_composer.config import EvidenceConfig
from skillmotion_composer.evidence import ExecutionEvidence, asset_penalty
from skillmotion_io.cli.main import main
from skillmotion_io.core.errors import UsageError
from skillmotion_io.ingest.admission import decide_admission
from skillmotion_io.ingest.robustness import RobustnessSpec, survival, trackers_with_robustness
from skillmotion_io.library.store import Library
from skillmotion_io.model import Evidence
from skillmotion_io.validation.evidence_checks import check_evidence
from skillmotion_io.validation.validator import validate_path

CLIPS = {"walk": ["gmt/motions/walk_stand.pkl"]}
WALK = "gmt/walk_stand.pkl"


def _robust(tracker: str, conditions: str, draws: int, survived: int) -> Evidence:
    result = "pass" if survived == draws else "fail" if survived == 0 else "warn"
    return Evidence(check="perturbed_trackability", result=result, tool=f"skillmotion.runner/{tracker}",
                    tool_version="test", time="2026-01-01T00:00:00Z",
                    measured={"tracker": tracker, "conditions": conditions, "draws": draws, "survived": survived})


def _nominal(tracker: str, result: str = "pass") -> Evidence:
    return Evidence(check="physical_trackability", result=result, tool=f"skillmotion.runner/{tracker}",
                    tool_version="test", time="2026-01-01T00:00:00Z",
                    measured={"tracker": tracker, "mean_joint_error": 0.05, "peak_joint_error": 0.1})


def test_survival_pools_the_entries_of_one_tracker_and_profile_only():
    ev = [_robust("twist2", "sim2real", 4, 3), _robust("twist2", "sim2real", 4, 1), _robust("twist2", "push", 4, 0),
          _robust("holosoma-wbt-ppo", "sim2real", 4, 0), _nominal("twist2")]
    assert survival(ev, "twist2", "sim2real") == pytest.approx(4 / 8)
    assert survival(ev, "twist2", "push") == 0.0
    assert survival(ev, "twist2", "latency") is None
    assert survival(ev, "holosoma-loco", "sim2real") is None


def test_robustness_never_decides_admission():
    """An asset every draw fell in stays admitted: the gate's rule reads the nominal check only."""
    adm = decide_admission([_nominal("twist2"), _robust("twist2", "sim2real", 4, 0)], [])
    assert adm.status == "admitted"
    assert trackers_with_robustness(adm, "sim2real") == {"twist2"} and trackers_with_robustness(adm, "push") == set()


def _Asset(*evidence: Evidence) -> SimpleNamespace:
    """What evidence is read from (``skillmotion_composer.evidence.Described``): the given entries, no exit
    feasibility."""
    return SimpleNamespace(execution=SimpleNamespace(admission=decide_admission(list(evidence), [])),
                           boundary=SimpleNamespace(exit=SimpleNamespace(feasibility=None)))


def test_the_composer_charges_falls_only_under_the_conditions_it_composes_for():
    cfg = EvidenceConfig()
    asset = _Asset(_nominal("twist2"), _robust("twist2", "sim2real", 4, 1))
    nominal = ExecutionEvidence.of(asset, "twist2")
    assert nominal.survival is None and "perturbed_falls" not in asset_penalty(nominal, cfg)
    perturbed = ExecutionEvidence.of(asset, "twist2", "sim2real")
    assert perturbed.survival == 0.25
    assert asset_penalty(perturbed, cfg)["perturbed_falls"] == pytest.approx(cfg.perturbed_falls * 0.75)
    # the other terms are the nominal evidence's, unchanged
    assert {k: v for k, v in asset_penalty(perturbed, cfg).items() if k != "perturbed_falls"} == \
        asset_penalty(nominal, cfg)
    assert "perturbed_falls" not in asset_penalty(ExecutionEvidence.of(asset, "twist2", "push"), cfg)
    # every draw got through: nothing to charge
    clean = ExecutionEvidence.of(_Asset(_nominal("twist2"), _robust("twist2", "sim2real", 4, 4)), "twist2", "sim2real")
    assert "perturbed_falls" not in asset_penalty(clean, cfg)


def _meta(*entries: dict) -> dict:
    return {"trajectory": {"num_frames": 10}, "execution": {"admission": {"evidence": list(entries)}}}


@pytest.mark.parametrize(("measured", "field"), [
    ({"conditions": "sim2real", "draws": 4, "survived": 2}, "tracker"),
    ({"tracker": "twist2", "draws": 4, "survived": 2}, "conditions"),
    ({"tracker": "twist2", "conditions": "nominal", "draws": 4, "survived": 2}, "conditions"),
    ({"tracker": "twist2", "conditions": "sim2real", "draws": 0, "survived": 0}, "draws"),
    ({"tracker": "twist2", "conditions": "sim2real", "draws": 4, "survived": 5}, "survived"),
    ({"tracker": "twist2", "conditions": "sim2real", "draws": 4, "survived": -1}, "survived"),
    ({"tracker": "twist2", "conditions": "sim2real", "draws": 4}, "survived"),
])
def test_malformed_robustness_evidence_is_skm518_naming_the_field(measured, field):
    found = check_evidence(_meta({"check": "perturbed_trackability", "result": "warn", "measured": measured}))
    assert [f.code for f in found] == ["SKM518"]
    assert found[0].field == f"execution.admission.evidence[0].measured.{field}"


def test_well_formed_and_skipped_robustness_evidence_pass():
    ok = {"check": "perturbed_trackability", "result": "warn",
          "measured": {"tracker": "twist2", "conditions": "sim2real", "draws": 4, "survived": 3}}
    assert check_evidence(_meta(ok)) == []
    assert check_evidence(_meta({"check": "perturbed_trackability", "result": "skip", "measured": {}})) == []


def test_a_spec_for_nominal_or_no_draws_is_a_usage_error():
    with pytest.raises(UsageError, match="perturbation profile"):
        RobustnessSpec("twist2", "nominal", 4)
    with pytest.raises(UsageError, match="--draws"):
        RobustnessSpec("twist2", "sim2real", 0)


@pytest.fixture(scope="module")
def gated(labelled_library, tmp_path_factory) -> Path:
    return labelled_library(tmp_path_factory.mktemp("rob") / "lib.skm-lib", CLIPS)


def _run(capsys, *argv: str) -> tuple[int, dict]:
    code = main(["library", "check-tracking", *argv, "--workers", "1", "--json"])
    return code, json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_check_tracking_under_a_profile_appends_robustness_and_keeps_statuses(gated, tmp_path, capsys):
    """Real MuJoCo with TWIST2: two draws of sim2real on a real walk; the status and the exit stay, the
    entry validates, and a rerun under the same profile has nothing to do."""
    path = tmp_path / "lib.skm-lib"
    shutil.copytree(gated, path)
    with Library(path) as lib:
        before = lib.get(WALK)
    code, doc = _run(capsys, str(path), "--trackers", "twist2", "--conditions", "sim2real", "--draws", "2")
    assert code == 0 and doc["conditions"] == "sim2real" and doc["draws"] == 2
    assert doc["counts"]["twist2"]["checked"] == 1 and doc["changed"] == []
    with Library(path) as lib:
        after = lib.get(WALK)
    added = [e for e in after.execution.admission.evidence if e.check == "perturbed_trackability"]
    assert len(added) == 1
    m = added[0].measured
    assert (m["tracker"], m["conditions"], m["draws"], m["seeds"]) == ("twist2", "sim2real", 2, [0, 1])
    assert 0 <= m["survived"] <= 2 and len(m["fall_times"]) == 2 - m["survived"]
    assert after.execution.admission.status == before.execution.admission.status
    assert after.boundary.exit.feasibility == before.boundary.exit.feasibility
    assert all(r.is_valid() for r in validate_path(path))
    code, doc = _run(capsys, str(path), "--trackers", "twist2", "--conditions", "sim2real", "--draws", "2")
    assert code == 0 and doc["counts"]["twist2"]["checked"] == 0
    assert main(["library", "show", str(path), WALK]) == 0  # what a user reads back
    shown = capsys.readouterr().out
    assert f"perturbed_trackability: {added[0].result} (twist2, {m['survived']}/2 draws of sim2real got through)" in shown


def test_check_tracking_refuses_an_unknown_profile_before_any_work(gated, tmp_path, capsys):
    out = tmp_path / "new.skm-lib"
    code = main(["library", "check-tracking", str(gated), "--trackers", "twist2", "--conditions", "storm",
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "unknown perturbation profile 'storm'" in err and "sim2real" in err
    assert not out.exists()
