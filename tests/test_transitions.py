"""CHOREO's transition family and its choice by estimated risk under declared conditions (no episodes)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from skillmotion_composer.api import compose_labels
from skillmotion_composer.clip import Clip
from skillmotion_composer.config import DEFAULT_CONFIG, RiskConfig
from skillmotion_composer.library_source import SkillSource
from skillmotion_composer.seams import spring_offset
from skillmotion_composer.transition_risk import PriorRiskModel, choose_option
from skillmotion_composer.transitions import FamilyBuilder, TransitionOption, seam_grid, shortest_seam_s
from skillmotion_composer.validation import JointBounds
from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.ingest.admission import admit
from skillmotion_io.model.composition import CompositionBoundary
from skillmotion_io.motion.standing import make_standing_asset
from skillmotion_io.motion.synthetic import generated_clip

PROFILE = "unitree_g1_29dof"
FPS = 30.0


@pytest.fixture(scope="module")
def source() -> SkillSource:
    wave = generated_clip("wave", seconds=3.0, seed=1, created="2026-01-01T00:00:00Z")
    walk = generated_clip("walk_forward", seconds=3.0, seed=2, created="2026-01-01T00:00:00Z")
    return SkillSource(clips={"wave": [Clip(admit(wave))], "walk": [Clip(admit(walk))]},
                       standing=Clip(admit(make_standing_asset(level=False))), embodiment=PROFILE,
                       entries=[], other_embodiments={})


def _bounds(source: SkillSource) -> JointBounds:
    return JointBounds.of(get_profile(PROFILE), source.clips["wave"][0].joint_names)


def _state(q: np.ndarray, qd: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return q, np.full_like(q, qd), np.zeros_like(q)


def test_the_shortest_seam_is_set_by_the_velocity_and_acceleration_limits(source):
    b = _bounds(source)
    qa = np.zeros(len(b.names))
    qb = qa.copy()
    qb[0] = 1.0  # one joint 1 rad away
    t = shortest_seam_s(qa, qb, b, DEFAULT_CONFIG.bounds, FPS)
    assert t == pytest.approx(max(1.875 / b.velocity[0], np.sqrt(5.7735 / DEFAULT_CONFIG.bounds.joint_acc), 2 / FPS))
    # a quintic that long reaches the limit it was sized by and no more
    seams = FamilyBuilder(b, DEFAULT_CONFIG.family, DEFAULT_CONFIG.bounds, 0.05, FPS).seams(
        _state(qa), _state(qb), 1.0, 3.0)
    assert seams[0].seam_s[0] >= t - 1e-9 and seams[0].peak_speed <= 1.0 + 1e-6
    assert [s.seam_s[0] for s in seams] == sorted(s.seam_s[0] for s in seams)  # shortest first, up to 3 s
    assert seams[-1].seam_s[0] <= 3.0 + 1 / FPS


def test_seam_grid_keeps_distinct_frame_counts_up_to_the_longest():
    assert seam_grid(0.1, 0.5, (1.0, 1.5, 2.0, 3.0, 4.0, 6.0), 30.0) == [3, 5, 6, 9, 12]
    assert seam_grid(0.01, 1.0, (1.0, 2.0), 30.0) == [2]  # never under two frame intervals


def test_the_spring_offset_is_continuous_and_decays():
    x0, v0 = np.array([0.4, -0.2]), np.array([1.0, 0.0])
    t = np.arange(0, 61) / 30.0
    off = spring_offset(x0, v0, 0.1, t)
    assert np.allclose(off[0], x0)  # position continuous
    assert np.allclose((spring_offset(x0, v0, 0.1, np.array([1e-6]))[0] - x0) / 1e-6, v0, atol=1e-3)  # and velocity
    assert np.all(np.abs(off[18]) < 0.01 * np.abs(x0).max() + 1e-12)  # six half-lives: under 1 %
    slower = spring_offset(x0, v0, 0.2, t)
    assert np.abs(slower[9]).sum() > np.abs(off[9]).sum()  # a longer half-life decays later


def test_a_blend_starts_at_the_exit_state_and_ends_on_the_successor(source):
    b = _bounds(source)
    walk = source.clips["walk"][0]
    fam = FamilyBuilder(b, DEFAULT_CONFIG.family, DEFAULT_CONFIG.bounds, 0.05, FPS)
    a = (walk.q[0] + 0.2, walk.qd[0], walk.qdd[0])
    blends = fam.blends(a, (walk.q, walk.qd, walk.qdd), 1.0)
    assert [o.half_life_s for o in blends] == list(DEFAULT_CONFIG.family.half_lives_s)
    q = fam.blend_q(a, walk.q[:18], walk.qd[:18], 0.1)
    assert np.abs(q[0] - a[0]).max() < np.abs(walk.q[0] - a[0]).max()  # already on the way from the exit
    assert np.abs(q[-1] - walk.q[17]).max() < 0.01  # and back on the successor after six half-lives
    assert all(o.ok for o in blends) and blends[0].exposure_s < blends[-1].exposure_s


def _opt(kind: str, exposure: float, peak: float, d: float = 4.0, ok: bool = True) -> TransitionOption:
    return TransitionOption(kind, (exposure,) if kind in ("seam", "bridge") else (), 0.1 if kind == "blend" else None,
                            exposure, d, peak, 0.0 if ok else 1.0, () if ok else ("joint limit",))


def test_nominally_the_papers_choice_stands_and_perturbed_the_least_risky():
    family = [_opt("cut", 0.0, 3.0), _opt("blend", 0.144, 0.6), _opt("seam", 0.3, 0.5), _opt("seam", 1.0, 0.2),
              _opt("bridge", 2.0, 0.2)]
    paper = 4  # the CHOREO rule bridged (d >= delta)
    nominal = PriorRiskModel(RiskConfig(), "nominal", "twist2")
    risks = [nominal.estimate(o, 1.0 if o.kind == "bridge" else 0.0).risk for o in family]
    assert risks == [0.0] * 5 and choose_option(family, risks, paper, RiskConfig().tolerance) == paper
    perturbed = PriorRiskModel(RiskConfig(), "sim2real", "twist2")
    risks = [perturbed.estimate(o, 1.0 if o.kind == "bridge" else 0.0).risk for o in family]
    assert risks[4] > risks[3] > risks[2] > risks[1] and risks[0] < risks[2]  # long synthetic motion costs most
    k = choose_option(family, risks, paper, RiskConfig().tolerance)
    assert family[k].kind in ("cut", "blend") and risks[k] <= min(risks) + RiskConfig().tolerance
    # among the equally safe, the smoothest: the blend asks less joint speed than the cut
    assert family[k].kind == "blend"
    assert perturbed.source.startswith("prior-1:perturbed(sim2real)") and "twist2" in perturbed.source


def test_an_option_failing_validation_is_not_chosen_unless_it_is_the_papers():
    family = [_opt("cut", 0.0, 3.0), _opt("blend", 0.144, 0.6, ok=False), _opt("seam", 0.5, 0.3)]
    risks = [0.0008, 0.0001, 0.01]
    assert choose_option(family, risks, 2, 0.001) == 0  # the blend is safer but breaks a bound
    assert choose_option(family, [0.0, 0.0, 0.0], 1, 0.001) == 1  # the paper's least-violating one stands


def test_composition_records_the_kind_risk_and_source_of_every_boundary(source):
    nominal = compose_labels(["wave", "walk", "wave"], source)
    perturbed = compose_labels(["wave", "walk", "wave"], source, config=replace(DEFAULT_CONFIG, conditions="sim2real"))
    for composed, cond in ((nominal, "nominal"), (perturbed, "sim2real")):
        comp = composed.asset.semantic.provenance.composition
        assert comp.config["conditions"] == cond
        for b in comp.boundaries:
            assert b.decision in ("seam", "bridge", "blend", "cut") and b.risk is not None and 0 <= b.risk <= 1
            assert f"({cond})" in (b.risk_source or "")
            assert (b.half_life_s is not None) == (b.decision == "blend")
            assert CompositionBoundary.from_dict(b.to_dict()) == b
    # nominally the risk model cannot tell kinds apart: the CHOREO rule's composition, risk 0
    plain = compose_labels(["wave", "walk", "wave"], source,
                           config=replace(DEFAULT_CONFIG, risk=replace(RiskConfig(), tolerance=1.0)))
    assert nominal.asset.trajectory.content_sha256() == plain.asset.trajectory.content_sha256()
    assert all(b.risk == 0.0 for b in nominal.asset.semantic.provenance.composition.boundaries)


def test_a_blend_composition_is_continuous_where_a_cut_jumps(source):
    cfg = replace(DEFAULT_CONFIG, conditions="sim2real")
    composed = compose_labels(["wave", "walk"], source, config=cfg)
    comp = composed.asset.semantic.provenance.composition
    q = np.asarray(composed.asset.trajectory.joint_pos, dtype=np.float64)
    b = comp.boundaries[0]
    seg = next(s for s in comp.segments if s.kind != "skill") if len(comp.segments) > 2 else None
    if b.decision == "cut":
        assert seg is None
    else:  # the transition's frames move no faster than the limits allow
        assert seg is not None
        jump = np.abs(np.diff(q[seg.start_frame - 1:seg.end_frame + 1], axis=0)).max()
        assert jump * 30.0 <= np.max(_bounds(source).velocity) + 1e-6


def test_the_benchmark_reports_each_kinds_share_and_hazard():
    from skillmotion_bench.long_horizon import by_kind

    attempted = [{"decision": "blend", "fall_attributed": False}, {"decision": "blend", "fall_attributed": True},
                 {"decision": "seam", "fall_attributed": False}, {"decision": "cut", "fall_attributed": False}]
    kinds = by_kind(attempted, 5)
    assert kinds["blend"]["share"]["k"] == 2 and kinds["blend"]["share"]["n"] == 4
    assert kinds["blend"]["hazard"]["k"] == 1 and kinds["blend"]["hazard"]["n"] == 2
    assert kinds["seam"]["hazard"]["k"] == 0 and set(kinds) == {"blend", "seam", "cut"}


def test_choreo_declares_the_protocols_conditions_and_the_nominal_row_does_not():
    from skillmotion_bench.long_horizon import bench_composer

    assert bench_composer("choreo", "twist2", "sim2real")[0].conditions == "sim2real"
    assert bench_composer("choreo-nominal", "twist2", "sim2real")[0].conditions == "nominal"
    assert bench_composer("direct", "twist2", "sim2real")[0].conditions == "sim2real"  # baselines ignore it


def test_trial_noise_runs_one_seed_of_a_repeated_run_alone():
    from argparse import Namespace

    from skillmotion_bench.long_horizon import EpisodeJob
    from skillmotion_bench.protocol import from_args
    from skillmotion_io.core.errors import UsageError

    one = from_args(Namespace(perturb="sim2real", seeds=1, seed=3, trial_noise=0.02))
    three = from_args(Namespace(perturb="sim2real", seeds=3, seed=3))
    assert one.seeds == (3,) and one.joint_noise_rad == three.joint_noise_rad == 0.02
    job = dict(task_id="t", plan=("a", "b"), method="direct", variant="direct", library="L", seed=3, perturb="sim2real")
    assert EpisodeJob(**job, joint_noise_rad=one.joint_noise_rad).key == \
        EpisodeJob(**job, joint_noise_rad=three.joint_noise_rad).key
    with pytest.raises(UsageError, match="--trial-noise"):
        from_args(Namespace(perturb="sim2real", seeds=1, trial_noise=-1.0))


@pytest.mark.slow
def test_verifying_the_family_under_perturbation_draws_records_what_it_ran(source):
    from skillmotion_composer.transition_verifier import load_verifier

    cfg = replace(DEFAULT_CONFIG, conditions="sim2real", verify=replace(DEFAULT_CONFIG.verify, draws=2, options=2))
    composed = compose_labels(["wave", "walk"], source, config=cfg, verifier=load_verifier())
    b = composed.asset.semantic.provenance.composition.boundaries[0]
    assert b.verification is not None and b.verification["tried"] == 2 and 0 <= b.verification["chosen"] < 2
    assert b.risk_source == "verified:2 draws(sim2real):twist2" and b.risk in (0.0, 0.5, 1.0)
