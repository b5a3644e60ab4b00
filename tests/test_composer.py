"""The composer: seams, alignment, d, the delta rule, baselines, and real-clip composition."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from skillmotion_composer.align import alignment_for, planar_transform
from skillmotion_composer.api import compose_labels
from skillmotion_composer.clip import Clip
from skillmotion_composer.compose import METHODS, Composer
from skillmotion_composer.config import DEFAULT_CONFIG, CostConfig
from skillmotion_composer.cost import BoundaryState, contact_term, mismatch, mismatch_matrix
from skillmotion_composer.errors import CompositionError
from skillmotion_composer.library_source import SkillSource
from skillmotion_composer.seams import evaluate, quintic_coefficients, seam_duration
from skillmotion_io import rotations
from skillmotion_io.ingest.admission import admit
from skillmotion_io.library.store import Library
from skillmotion_io.model import ExitFeasibility
from skillmotion_io.motion.standing import make_standing_asset
from skillmotion_io.motion.synthetic import generated_clip

REAL = {
    "walk": ["twist2/example_motions/0807_yanjie_walk_003.pkl", "twist2/example_motions/0807_yanjie_walk_008.pkl"],
    "squat": ["gmt/motions/squat.pkl"],
    "dance": ["gmt/motions/dance_waltz.pkl"],
    "kick": [
        "asap/g1_29dof_anneal_23dof/TairanTestbed/singles/"
        "0-motions_raw_tairantestbed_smpl_video_kick_level3_filter_amass.pkl"],
}
PLANS = [["walk", "squat", "kick"], ["squat", "dance", "walk", "kick"], ["kick", "walk", "squat", "dance", "walk"],
         ["dance", "kick", "squat", "walk", "dance", "squat"]]
SEAM_DQ_BOUND = 0.16  # rad per frame: the measured 99th percentile of frame-to-frame jumps inside clips


def state(q: float = 0.0, qd: float = 0.0, h: float = 0.78, v: tuple = (0.0, 0.0, 0.0), contacts=(1, 1),
          conf=(1, 1), n: int = 29) -> BoundaryState:
    return BoundaryState(q=np.full(n, q), qd=np.full(n, qd), qdd=np.zeros(n), height=h, v_heading=np.array(v),
                         contacts=np.array(contacts, float), confidence=np.array(conf, float))


def test_quintic_matches_position_velocity_and_acceleration_at_both_ends():
    x0, v0, a0 = np.array([0.2, -1.0]), np.array([1.5, 0.0]), np.array([-3.0, 2.0])
    x1, v1, a1 = np.array([1.0, 0.5]), np.array([-0.5, 0.7]), np.array([4.0, -1.0])
    T = 0.7
    c = quintic_coefficients(x0, v0, a0, x1, v1, a1, T)
    for deriv, start, end in ((0, x0, x1), (1, v0, v1), (2, a0, a1)):
        values = evaluate(c, np.array([0.0, T]), derivative=deriv)
        assert np.allclose(values[0], start, atol=1e-9) and np.allclose(values[1], end, atol=1e-9)


def test_seam_length_grows_with_the_gap():
    kw = dict(min_s=0.5, max_s=1.5, joint_speed=3.0, height_speed=0.4, planar_speed=1.0)
    assert seam_duration(0.1, 0.0, 0.0, **kw) == 0.5
    assert seam_duration(0.0, 0.2, 0.0, **kw) == pytest.approx(1.875 * 0.2 / 0.4)
    assert seam_duration(0.0, 0.5, 0.0, **kw) == 1.5  # a 0.5 m height change: as long as allowed


def test_mismatch_against_a_hand_computed_case():
    a = state(q=0.3, qd=1.0, h=0.80, v=(0.5, 0.0, 0.0))
    b = state(q=0.0, qd=0.0, h=0.75, v=(0.0, 0.0, 0.0))
    d, terms = mismatch(a, b)
    # sum_nu w/(m sigma^2) ||dy||^2: q: 29*0.09/(29*0.09) = 1; qd: 29*1/(29*4) = 0.25; h: 0.0025/0.0025 = 1;
    # v: 0.25/(3*0.25) = 1/3; contacts equal: 0
    assert terms == pytest.approx({"q": 1.0, "qd": 0.25, "h": 1.0, "v": 1 / 3, "c": 0.0})
    assert d == pytest.approx(1.0 + 0.25 + 1.0 + 1 / 3)
    weighted, _ = mismatch(a, b, CostConfig(w_h=2.0))
    assert weighted == pytest.approx(d + 1.0)
    assert mismatch_matrix([a, b], [b, a])[0, 0] == pytest.approx(d)


def test_unknown_contacts_are_left_out_not_counted_as_no_contact():
    standing = state(contacts=(1, 1), conf=(1, 1))
    unknown = state(contacts=(0, 0), conf=(0, 0))
    assert contact_term(standing, unknown) == 0.0
    one_known = state(contacts=(0, 0), conf=(1, 0))  # left foot known in the air, right unknown
    assert contact_term(standing, one_known) == 1.0
    half = state(contacts=(1, 0), conf=(1, 1))
    assert contact_term(standing, half) == 0.5
    assert mismatch_matrix([standing], [one_known])[0, 0] == pytest.approx(mismatch(standing, one_known)[0])


def test_alignment_continues_the_predecessor():
    prev_pos, prev_quat = np.array([2.0, 1.0, 0.8]), rotations.yaw_quat(np.pi / 2)
    prev_vel = np.array([0.0, 0.5, 0.0])  # walking along +y
    nxt_pos, nxt_quat = np.array([-3.0, 4.0, 0.7]), rotations.yaw_quat(0.3)
    dyaw, target = alignment_for(prev_pos, prev_quat, prev_vel, 0.0, nxt_pos, nxt_quat, np.array([0.5, 0, 0]), 0.0,
                                 lead_s=0.4)
    assert target[:2] == pytest.approx([2.0, 1.2])  # 0.4 s further at 0.5 m/s
    pos, quat, _ = planar_transform(nxt_pos[None], nxt_quat[None], np.zeros((1, 3)), pivot=nxt_pos, dyaw=dyaw,
                                    target=target)
    assert pos[0, :2] == pytest.approx([2.0, 1.2]) and pos[0, 2] == pytest.approx(0.7)  # height untouched
    assert float(rotations.yaw(quat[0])) == pytest.approx(np.pi / 2)


@pytest.fixture(scope="module")
def real_source(labelled_library, tmp_path_factory) -> SkillSource:
    lib_path = labelled_library(tmp_path_factory.mktemp("complib") / "lib.skm-lib", REAL)
    with Library(lib_path) as lib:
        return SkillSource.from_library(lib)


def test_composing_real_clips_beats_direct_switching_with_bounded_seams(real_source):
    dq = {m: [] for m in ("choreo", "direct")}
    for plan in PLANS:
        for method in dq:
            composed = compose_labels(plan, real_source, method=method)
            dq[method].append(composed.metrics["dq_seam_mean"])
            if method == "choreo":
                assert composed.metrics["dq_seam_max"] < SEAM_DQ_BOUND, composed.metrics["transitions"]
                comp = composed.asset.semantic.provenance.composition
                assert [b.decision for b in comp.boundaries] and len(comp.boundaries) == len(plan) - 1
                kinds = [s.kind for s in comp.segments]
                assert kinds.count("skill") == len(plan)
    assert np.mean(dq["choreo"]) < 0.5 * np.mean(dq["direct"]), dq


def test_every_method_gives_a_valid_composed_asset(real_source, tmp_path):
    from skillmotion_io.codecs import write_asset
    from skillmotion_io.io import read_asset
    from skillmotion_io.validation.validator import validate_path

    for method in METHODS:
        composed = compose_labels(PLANS[0], real_source, method=method)
        path = tmp_path / f"{method}.skm.zip"
        write_asset(composed.asset, path)
        assert all(r.is_valid() for r in validate_path(path)), method
        back = read_asset(path)
        assert back.semantic.provenance.source_kind == "composed"
        assert back.semantic.provenance.composition == composed.asset.semantic.provenance.composition
        segs = back.semantic.provenance.composition.segments
        assert segs[0].start_frame == 0 and segs[-1].end_frame == back.trajectory.num_frames
        assert all(a.end_frame == b.start_frame for a, b in zip(segs, segs[1:]))


def test_delta_decides_between_seam_and_bridge(real_source):
    seams = compose_labels(PLANS[1], real_source, config=replace(DEFAULT_CONFIG, delta=1e9))
    bridges = compose_labels(PLANS[1], real_source, config=replace(DEFAULT_CONFIG, delta=0.0))
    assert {b.decision for b in seams.asset.semantic.provenance.composition.boundaries} == {"seam"}
    comp = bridges.asset.semantic.provenance.composition
    assert {b.decision for b in comp.boundaries} == {"bridge"}
    assert [s.kind for s in comp.segments].count("bridge") == len(PLANS[1]) - 1


def test_state_conditioned_entry_picks_the_better_asset(real_source):
    plan = ["squat", "walk"]
    matched = compose_labels(plan, real_source)
    static = compose_labels(plan, real_source, config=replace(DEFAULT_CONFIG, compatibility=False))
    d_matched = matched.asset.semantic.provenance.composition.boundaries[0].d
    d_static = static.asset.semantic.provenance.composition.boundaries[0].d
    assert d_matched <= d_static
    assert static.asset.semantic.provenance.composition.boundaries[0].entry_frame == 0


def test_an_exit_the_gate_found_unsurvivable_is_never_used(real_source):
    kick = real_source.clips["kick"][0]
    latest = kick.exit_frames[0] - 5
    feas = ExitFeasibility(feasible=False, latest_feasible_frame=latest, tracker="twist2", transition_s=0.5,
                           stand_s=1.5, checked_frames=(kick.n - 1, latest))
    asset = kick.asset.replace(boundary=replace(kick.asset.boundary,
                                                exit=replace(kick.asset.boundary.exit, feasibility=feas)))
    clips = {**real_source.clips, "kick": [Clip(asset)]}
    result = Composer(clips, standing=real_source.standing, profile="unitree_g1_29dof").compose(["kick", "walk"])
    assert result.boundaries[0].exit_frame <= latest
    never = replace(feas, latest_feasible_frame=None)
    asset2 = asset.replace(boundary=replace(asset.boundary, exit=replace(asset.boundary.exit, feasibility=never)))
    composer = Composer({**clips, "kick": [Clip(asset2)]}, standing=real_source.standing, profile="unitree_g1_29dof")
    # plain concatenation composes this plan, so CHOREO does too: from the last frame, and says so
    left = composer.compose(["kick", "walk"]).boundaries[0]
    assert left.exit_frame == kick.n - 1 and any("no feasible exit" in w for w in left.warnings)
    assert composer.compose(["walk", "kick"]).chosen[-1] == asset2.id  # as the last skill it is fine


def test_when_every_transition_breaks_a_bound_the_least_violating_is_used_and_recorded(real_source):
    strict = replace(DEFAULT_CONFIG, bounds=replace(DEFAULT_CONFIG.bounds, joint_acc=1e-6))
    b = compose_labels(["walk", "squat"], real_source, config=strict).asset.semantic.provenance.composition.boundaries[0]
    assert b.rejected and all("acceleration" in r for r in b.rejected)
    assert any("least-violating" in w for w in b.warnings)
    loose = compose_labels(["walk", "squat"], real_source, config=replace(strict, bridge_validation=False))
    lb = loose.asset.semantic.provenance.composition.boundaries[0]
    assert lb.decision == "seam" and not lb.warnings and not lb.rejected


def test_without_a_standing_asset_a_bridge_becomes_a_seam_and_says_how_to_enable_bridges(real_source):
    no_stand = replace(real_source, standing=None)
    comp = compose_labels(["walk", "squat"], no_stand, config=replace(DEFAULT_CONFIG, delta=0.0)
                          ).asset.semantic.provenance.composition
    assert [b.decision for b in comp.boundaries] == ["seam"]
    assert "add-standing" in comp.boundaries[0].warnings[-1]
    with pytest.raises(CompositionError, match="standing asset"):  # the stand-bridge baseline needs one
        compose_labels(["walk", "squat"], no_stand, method="stand-bridge")


def test_assets_of_another_embodiment_are_a_clear_error(wave, tmp_path):
    other = generated_clip("wave", seconds=2.0, seed=1, profile_name="unitree_g1_23dof")
    lib_path = tmp_path / "lib.skm-lib"
    with Library(lib_path, mode="a") as lib:
        lib.add(admit(wave))
        lib.add(admit(other.replace(id="other/wave", semantic=replace(other.semantic, label="salute"))))
    with Library(lib_path) as lib:
        src = SkillSource.from_library(lib)
    with pytest.raises(CompositionError, match="unitree_g1_23dof"):
        compose_labels(["wave", "salute"], src)


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", *args], capture_output=True, text=True)


@pytest.mark.slow
def test_compose_cli_plans_composes_and_writes(real_source, tmp_path):
    lib = tmp_path / "lib.skm-lib"
    with Library(lib, mode="a") as out:
        for clips in real_source.clips.values():
            out.add_many([c.asset for c in clips])
    seq = tmp_path / "seq.skm.zip"
    res = run_cli("compose", "walk, then squat, then kick twice", "-L", str(lib), "-o", str(seq), "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert [s["label"] for s in doc["plan"]["steps"]] == ["walk", "squat", "kick", "kick"]
    assert len(doc["composition"]["boundaries"]) == 3 and seq.exists()
    bad = run_cli("compose", "do a backflip", "-L", str(lib), "-o", str(tmp_path / "x.skm.zip"))
    assert bad.returncode == 1 and "backflip" in bad.stderr and not (tmp_path / "x.skm.zip").exists()
    empty = run_cli("compose", "", "-L", str(lib), "-o", str(tmp_path / "y.skm.zip"))
    assert empty.returncode == 2 and not (tmp_path / "y.skm.zip").exists()
    text = run_cli("compose", "--plan", "squat,walk", "-L", str(lib), "--method", "stand-bridge")
    assert text.returncode == 0 and "-> bridge" in text.stdout


def test_composition_of_synthetic_clips_is_deterministic(wave, walk):
    src = SkillSource(clips={"wave": [Clip(admit(wave))], "walk": [Clip(admit(walk))]},
                      standing=Clip(admit(make_standing_asset(level=False))), embodiment="unitree_g1_29dof",
                      entries=[], other_embodiments={})
    a = compose_labels(["wave", "walk", "wave"], src)
    b = compose_labels(["wave", "walk", "wave"], src)
    assert np.array_equal(a.asset.trajectory.joint_pos, b.asset.trajectory.joint_pos)
    assert a.asset.trajectory.content_sha256() == b.asset.trajectory.content_sha256()


def test_plans_with_unknown_labels_fail_before_anything_is_built(real_source):
    with pytest.raises(CompositionError, match="no admitted asset"):
        Composer(real_source.clips, standing=real_source.standing, profile="unitree_g1_29dof").compose(
            ["walk", "moonwalk"])
