"""The fitted transition-feasibility model: its artifact and card, its fit, and how CHOREO uses it (no episodes)."""

from __future__ import annotations

import gzip
import json
import shlex
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from skillmotion_bench.feasibility_fit import auc, fit, read_rows, support
from skillmotion_composer.api import compose_labels
from skillmotion_composer.clip import Clip
from skillmotion_composer.config import DEFAULT_CONFIG, RiskConfig
from skillmotion_composer.feasibility import (
    FEATURES,
    KIND_OF,
    FeasibilityModel,
    PairState,
    artifact_name,
    features,
    model_for,
    shipped_model,
    shipped_models,
)
from skillmotion_composer.library_source import SkillSource
from skillmotion_composer.transition_risk import choose_option
from skillmotion_composer.transitions import TransitionOption
from skillmotion_io.checksums import file_sha256
from skillmotion_io.ingest.admission import admit
from skillmotion_io.motion.standing import make_standing_asset
from skillmotion_io.motion.synthetic import generated_clip

REPO = Path(__file__).resolve().parents[1]
ROWS = REPO / "bench" / "results" / "transition_model" / "boundaries_seed3.jsonl.gz"
HELD_OUT = ROWS.with_name("boundaries_seed4.jsonl.gz")
PAIR = PairState(1.0, 1.0, 0.1, 0.1)


def test_the_shipped_model_names_its_records_features_scores_and_refit_command():
    model = shipped_model()
    assert model is not None and model.version == "feasibility-1"
    card = model.card
    assert card["training_rows_sha256"] == file_sha256(ROWS)
    assert card["trained_on"]["trial_seeds"] == [3]  # what it was fitted on; reports use other seeds
    assert card["cross_validated"]["grouped_by"] == "task" and 0.5 < card["cross_validated"]["auc"] <= 1
    assert card["refit"].startswith("python -m skillmotion_bench.feasibility_fit")
    assert card["held_out"]["rows_sha256"] == file_sha256(HELD_OUT)
    assert {r["seed"] for r in read_rows(HELD_OUT)} == {4}  # a trial seed the fit never saw
    assert len(model.coef) == len(FEATURES) == len(model.mean) == len(model.scale)
    assert model.covers("sim2real", "twist2") and not model.covers("nominal", "twist2")
    assert not model.covers("sim2real", "holosoma-wbt-ppo")  # TWIST2's records do not price another tracker


def _refit_args(model: FeasibilityModel) -> dict[str, str]:
    words = shlex.split(model.card["refit"])
    assert words[:3] == ["python", "-m", "skillmotion_bench.feasibility_fit"]
    return dict(zip(words[3::2], words[4::2]))


@pytest.mark.parametrize("model", shipped_models(), ids=lambda m: "+".join(m.trackers))
def test_every_shipped_model_is_one_trackers_fitted_on_committed_rows_and_scored_on_other_seeds(model):
    args = _refit_args(model)
    (tracker,) = model.trackers
    assert args["--out"] == f"composer/models/{artifact_name(tracker)}"
    assert (REPO / args["--out"]).is_file() and (REPO / args["--card"]).is_file()
    rows, held = read_rows(REPO / args["--rows"]), read_rows(REPO / args["--holdout"])
    assert model.card["training_rows_sha256"] == file_sha256(REPO / args["--rows"])
    assert model.card["held_out"]["rows_sha256"] == file_sha256(REPO / args["--holdout"])
    trained = set(model.card["trained_on"]["trial_seeds"])
    assert trained == {r["seed"] for r in rows if r["tracker"] == tracker}
    assert trained.isdisjoint(r["seed"] for r in held)  # scored on trial seeds the fit never saw
    assert model_for("sim2real", tracker) is model and model_for("nominal", tracker) is None
    assert shipped_model(tracker) is model


@pytest.mark.slow
@pytest.mark.parametrize("model", shipped_models(), ids=lambda m: "+".join(m.trackers))
def test_refitting_on_the_committed_rows_gives_the_shipped_model(model):
    args = _refit_args(model)
    rows = REPO / args["--rows"]
    refit = fit(read_rows(rows), file_sha256(rows), tracker=args.get("--tracker"))
    assert np.allclose(refit.coef, model.coef) and refit.intercept == pytest.approx(model.intercept)
    assert refit.card["trained_on"] == model.card["trained_on"] and refit.trackers == model.trackers


def test_a_fit_needs_rows_of_its_tracker_with_both_outcomes():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="of tracker holosoma-wbt-ppo"):
        fit(_rows(50, "seam", 0.5, 5, rng), "x" * 64, tracker="holosoma-wbt-ppo")
    with pytest.raises(ValueError, match="both outcomes"):
        fit(_rows(50, "seam", 0.5, 0, rng), "x" * 64)


def test_a_model_with_other_features_is_refused():
    doc = shipped_model().to_dict()  # type: ignore[union-attr]
    assert FeasibilityModel.from_dict(doc) == shipped_model()
    with pytest.raises(ValueError, match="refit it"):
        FeasibilityModel.from_dict({**doc, "features": list(FEATURES[:-1])})


def _rows(n: int, kind: str, t: float, fall_every: int, rng: np.random.Generator) -> list[dict]:
    return [{"task_id": f"{kind}-{i % 40}", "decision": kind, "transition_s": t, "d": float(rng.uniform(0.5, 6)),
             "joint_speed_exit": 1.0, "joint_speed_entry": 1.0, "root_speed_exit": 0.1, "root_speed_entry": 0.1,
             "reached": True, "perturb": "sim2real", "seed": 1, "tracker": "twist2",
             "survived_2s": bool(fall_every == 0 or i % fall_every)} for i in range(n)]


@pytest.mark.slow
def test_the_fit_finds_the_riskier_kind_and_scores_it_on_held_out_rows():
    rng = np.random.default_rng(0)
    rows = _rows(600, "seam", 0.5, 0, rng) + _rows(600, "bridge", 2.5, 6, rng) + _rows(300, "direct", 0.0, 50, rng)
    held = _rows(200, "seam", 0.5, 0, rng) + _rows(200, "bridge", 2.5, 6, rng)
    model = fit(rows, "x" * 64, held, "y" * 64)
    seam, bridge = (model.risk(features(k, t, 2.0, PAIR)) for k, t in (("seam", 0.5), ("bridge", 2.5)))
    assert bridge > 0.1 > 0.01 > seam
    # the best any ranking can do here is about 0.78 (a bridge that fell ties with the five that did not)
    assert model.card["cross_validated"]["auc"] > 0.7 and model.card["held_out"]["auc"] > 0.7
    assert model.card["held_out"]["falls"] == 34 and model.card["held_out"]["rows_sha256"] == "y" * 64


def test_the_fit_records_each_kinds_range_of_lengths_and_offers_nothing_outside_it():
    rng = np.random.default_rng(1)
    rows = _rows(40, "seam", 0.3, 5, rng) + _rows(40, "hermite", 0.5, 0, rng) + _rows(40, "direct", 0.0, 4, rng)
    rows += [dict(rows[0], transition_s=0.05, reached=False), dict(rows[0], transition_s=3.0, perturb="nominal")]
    assert support(rows) == {"cut": (0.0, 0.0), "seam": (0.3, 0.5)}  # unreached and nominal rows do not count
    model = fit(rows, "x" * 64)
    assert model.support == support(rows)
    assert model.offers("seam", 0.3) and model.offers("hermite", 0.4) and model.offers("direct", 0.0)
    assert not model.offers("seam", 0.1) and not model.offers("seam", 0.6)  # its duration term would extrapolate
    assert not model.offers("blend", 0.6) and not model.offers("bridge", 2.0)  # kinds it never saw
    again = FeasibilityModel.from_dict(json.loads(json.dumps(model.to_dict())))
    assert again.offers("seam", 0.5) and not again.offers("seam", 0.1)
    unbounded = replace(model, support={})  # a model written before supports were recorded
    assert unbounded.offers("seam", 0.1) and unbounded.offers("bridge", 2.0)


@pytest.mark.parametrize("model", shipped_models(), ids=lambda m: "+".join(m.trackers))
def test_every_shipped_model_records_the_support_of_the_kinds_it_was_fitted_on(model):
    kinds = {KIND_OF[k] for k in model.card["trained_on"]["by_decision"]}
    assert set(model.support) == kinds and all(lo <= hi for lo, hi in model.support.values())


def test_an_option_outside_the_models_support_is_not_chosen_unless_it_is_the_papers():
    opt = lambda kind, t: TransitionOption(kind, (t,), None, t, 1.0, 0.3)  # noqa: E731
    family = [opt("cut", 0.0), opt("seam", 0.07), opt("seam", 0.3), opt("seam", 0.5)]
    risks = [0.05, 0.01, 0.04, 0.045]
    offered = [True, False, True, True]
    assert choose_option(family, risks, 3, 0.0025, least_risk=True) == 1  # the short seam, unrestricted
    assert choose_option(family, risks, 3, 0.0025, least_risk=True, offered=offered) == 2  # the least risky offered
    assert choose_option(family, risks, 1, 0.0025, least_risk=True, offered=offered) == 1  # the paper's stands
    assert choose_option(family, risks, 3, 0.0025, least_risk=True, second=1, offered=offered) == 1


def test_auc_counts_ties_half_and_needs_both_outcomes():
    assert auc(np.array([1, 0]), np.array([0.9, 0.1])) == 1.0
    assert auc(np.array([1, 0]), np.array([0.5, 0.5])) == 0.5
    assert auc(np.array([0, 0]), np.array([0.5, 0.1])) is None


def test_where_the_papers_bridge_is_unsafe_its_own_seam_is_the_fallback():
    opt = lambda kind, ok=True: TransitionOption(kind, (0.5,), None, 0.5, 1.0, 0.3, 0.0, () if ok else ("x",))  # noqa: E731
    family = [opt("cut"), opt("seam"), opt("seam"), opt("bridge")]
    risks = [0.003, 0.001, 0.0035, 0.02]
    assert choose_option(family, risks, 3, 0.0025, least_risk=True, second=2) == 2  # bridge out, paper's seam in
    assert choose_option(family, risks, 3, 0.0025, least_risk=True, second=None) == 1  # the least risky
    assert choose_option(family, risks, 3, 0.0025, least_risk=True, second=0) == 0  # 0.003 is within tolerance
    assert choose_option(family, [0.03, 0.001, 0.04, 0.02], 3, 0.0025, least_risk=True, second=2) == 1


@pytest.fixture(scope="module")
def source() -> SkillSource:
    wave = generated_clip("wave", seconds=3.0, seed=1, created="2026-01-01T00:00:00Z")
    walk = generated_clip("walk_forward", seconds=3.0, seed=2, created="2026-01-01T00:00:00Z")
    return SkillSource(clips={"wave": [Clip(admit(wave))], "walk": [Clip(admit(walk))]},
                       standing=Clip(admit(make_standing_asset(level=False))), embodiment="unitree_g1_29dof",
                       entries=[], other_embodiments={})


def test_perturbed_twist2_compositions_are_priced_by_the_model_and_others_by_the_prior(source):
    cfg = replace(DEFAULT_CONFIG, conditions="sim2real")
    fitted = compose_labels(["wave", "walk", "wave"], source, config=cfg)
    for b in fitted.asset.semantic.provenance.composition.boundaries:
        assert b.risk_source == "feasibility-1:perturbed(sim2real):twist2" and 0 < (b.risk or 0) < 1
    prior = compose_labels(["wave", "walk", "wave"], source, config=replace(cfg, risk=replace(RiskConfig(), fitted=False)))
    loco = compose_labels(["wave", "walk", "wave"], source, config=replace(cfg, tracker="holosoma-loco"))
    for composed in (prior, loco):  # no model of LOCO's records
        assert all((b.risk_source or "").startswith("prior-1:perturbed(sim2real)")
                   for b in composed.asset.semantic.provenance.composition.boundaries)
    wbt = compose_labels(["wave", "walk", "wave"], source, config=replace(cfg, tracker="holosoma-wbt-ppo"))
    assert all(b.risk_source == "feasibility-1:perturbed(sim2real):holosoma-wbt-ppo"
               for b in wbt.asset.semantic.provenance.composition.boundaries)
    nominal = compose_labels(["wave", "walk", "wave"], source)
    assert all((b.risk_source or "").startswith("prior-1:nominal")
               for b in nominal.asset.semantic.provenance.composition.boundaries)


def test_the_committed_rows_are_one_per_recorded_boundary_with_their_outcomes():
    with gzip.open(ROWS, "rt") as f:
        rows = [json.loads(line) for line in f]
    assert len(rows) == 4968 and all(r["composed_matches"] for r in rows)  # recomposed exactly as recorded
    keys = {(r["key"], r["index"]) for r in rows}
    assert len(keys) == len(rows)
    assert {r["seed"] for r in rows} == {3} and {r["perturb"] for r in rows} == {"sim2real"}
