"""Fall prediction and LOCO recovery on real clips with real pushes (TWIST2, holosoma LOCO, MuJoCo)."""

from __future__ import annotations

import json
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from fall_prediction import Push, pushed_episode, summary

from skillmotion_io import rotations
from skillmotion_io.ingest.convert_job import SourceFile, convert_file
from skillmotion_io.motion.standing import make_standing_asset
from skillmotion_runner.falls import PERSIST_STEPS
from skillmotion_runner.recovery.config import (
    DEFAULT_PREDICTOR,
    DEFAULT_RECOVERY,
    PredictorConfig,
    RecoveryConfig,
)
from skillmotion_runner.recovery.controllers.loco import RecoveryController, StepCommand, standing_reference
from skillmotion_runner.recovery.predict import Prediction, reference_feet_down, tilt
from skillmotion_runner.recovery.state import MeasuredState, measured_state
from skillmotion_runner.reference import Reference
from skillmotion_runner.routing import private_scene
from skillmotion_runner.scene import build_scene
from skillmotion_runner.stepping import initial_state
from skillmotion_runner.trackers import make_tracker
from skillmotion_runner.trackers.twist2 import TWIST2_SPEC

WALK = "twist2/example_motions/0807_yanjie_walk_008.pkl"
GMT_WALK = "gmt/motions/walk_stand.pkl"
STAND = RecoveryConfig(strategy="stand")


def reference(shared, rel: str) -> Reference:
    res = convert_file(SourceFile(path=shared / rel, dataset=rel.split("/")[0], licence=None, explicit=True))
    assert res.error is None, res.error
    return Reference.of_asset(res.assets[0])


def test_tilt_and_reference_support():
    assert tilt(np.array([1.0, 0, 0, 0])) == pytest.approx(0.0)
    q = rotations.quat_mul(rotations.yaw_quat(1.0), np.array([np.cos(0.15), np.sin(0.15), 0, 0]))
    assert tilt(q) == pytest.approx(0.3)  # yaw does not count
    low = {"left_foot1_collision": 0.01, "left_foot2_collision": 0.2, "right_foot1_collision": 0.3, "pelvis": 0.0}
    assert reference_feet_down(low) == 1


def test_configs_and_predictions_round_trip():
    assert PredictorConfig.from_dict(DEFAULT_PREDICTOR.to_dict()) == DEFAULT_PREDICTOR
    assert RecoveryConfig.from_dict(DEFAULT_RECOVERY.to_dict()) == DEFAULT_RECOVERY
    with pytest.raises(ValueError, match="angmomm"):
        PredictorConfig.from_dict({"angmomm": 1.0})
    p = Prediction(time=1.2, cause="angular momentum 9.0 kg m^2/s", values={"angmom": 9.0})
    assert Prediction.from_dict(p.to_dict()) == p


def test_recovery_options_round_trip_and_bad_ones_are_refused():
    custom = RecoveryConfig(strategy="stand", velocity_source="pelvis", velocity_gain=0.7, warm_start="target",
                            phase_start="lead", phase_advance_rad=0.8, stand_s=0.1, decay_s=0.0)
    doc = json.loads(json.dumps(custom.to_dict()))
    assert RecoveryConfig.from_dict(doc) == custom and doc["strategy"] == "stand"
    assert DEFAULT_RECOVERY.strategy == "step"
    with pytest.raises(ValueError, match="'strategy' is 'walk'"):
        RecoveryConfig.from_dict({"strategy": "walk"})
    with pytest.raises(ValueError, match="warm_start"):
        RecoveryConfig(warm_start="history")
    with pytest.raises(ValueError, match="min_command"):  # under LOCO's standing threshold it would not walk
        RecoveryConfig(min_command=0.05)
    with pytest.raises(ValueError, match="unknown field 'gain'"):
        RecoveryConfig.from_dict({"gain": 1.0})


def test_the_step_command_follows_the_measured_velocity_in_the_heading_frame_and_walks():
    """A robot facing +y moving at 0.6 m/s along -x: the command is 0.6 m/s to its left, LOCO walks;
    at rest the command is zero and LOCO takes its standing branch."""
    scene, d = _standing_twist2()
    yaw = rotations.yaw_quat(np.pi / 2)
    d.qpos[3:7] = yaw
    d.qvel[0] = -0.6
    controller = RecoveryController(config=RecoveryConfig(filter_s=0.0, decay_s=0.0, yaw_gain=0.0))
    controller.takeover(scene, d, 0.0, TWIST2_SPEC)
    cmd = StepCommand(controller.config, scene.model, d, 0.02)(0.0)
    assert cmd[1] == pytest.approx(0.6, abs=0.05) and abs(cmd[0]) < 0.05 and cmd[2] == 0.0
    controller.step()
    assert controller.tracker.walking and np.abs(controller.last_command).max() > 0.5
    assert np.allclose(controller.tracker.command(0.0)[:2], controller.last_command[:2])
    d.qvel[:] = 0.0
    mujoco.mj_forward(scene.model, d)
    assert not StepCommand(controller.config, scene.model, d, 0.02)(0.0).any()
    assert not StepCommand(STAND, scene.model, d, 0.02)(0.0).any()


def test_a_pushed_walk_is_predicted_before_the_fall_rule_and_a_plain_one_is_not(shared_motions, twist2_policy):
    ref = reference(shared_motions, WALK)
    plain = pushed_episode(ref, make_tracker("twist2"), None)
    assert plain["fall_time"] is None and plain["warned"] is None, plain
    pushed = pushed_episode(ref, make_tracker("twist2"), Push(700.0, 0.0, 1.0, 0.2))
    assert pushed["fall_time"] is not None, "a 700 N push for 0.2 s makes TWIST2 fall"
    warned = pushed["warned"]
    assert warned is not None and 1.0 < warned["issued"] < pushed["fall_time"], pushed
    assert pushed["rule_fired"] == pytest.approx(pushed["fall_time"] + (PERSIST_STEPS - 1) * 0.02)


def _standing_twist2():
    ref = Reference.of_asset(make_standing_asset())
    scene = private_scene(TWIST2_SPEC)
    d = scene.new_data()
    initial_state(scene, d, ref, np.random.default_rng(0), 0.0)
    return scene, d


def _pushed_recovery(force_n: float, config: RecoveryConfig = DEFAULT_RECOVERY
                     ) -> tuple[RecoveryController, str, float]:
    scene, d = _standing_twist2()
    controller = RecoveryController(config=config)
    controller.takeover(scene, d, 3.0, TWIST2_SPEC)
    m = scene.model
    assert m.opt.timestep == pytest.approx(0.005)  # LOCO's physics now, not TWIST2's 1 ms
    assert m.actuator_gainprm[:, 0] == pytest.approx(controller.tracker.spec.kp)
    status = None
    for _ in range(int(config.timeout_s / 0.02) + 1):
        pushing = 0.3 <= controller.t - controller.t0 < 0.5
        d.xfrc_applied[1, 0] = force_n if pushing else 0.0
        status = controller.step()
        if status.state != "running" and not pushing and controller.t - controller.t0 > 0.5:
            break
    assert status is not None
    back = controller.hand_back()
    assert m.opt.timestep == pytest.approx(0.001) and m.actuator_gainprm[:, 0] == pytest.approx(TWIST2_SPEC.kp)
    assert np.allclose(d.qpos[scene.joint_qpos], back.joint_pos) and np.allclose(d.qpos[:3], back.root_pos)
    return controller, status.state + ":" + status.reason, status.elapsed_s


def test_recovery_refuses_a_shared_scene():
    scene = build_scene(TWIST2_SPEC.scene_config())
    with pytest.raises(ValueError, match="private_scene"):
        RecoveryController().takeover(scene, scene.new_data(), 0.0, TWIST2_SPEC)


@pytest.mark.parametrize("config", [DEFAULT_RECOVERY, STAND], ids=["step", "stand"])
def test_loco_catches_a_pushed_robot_and_a_push_too_strong_fails(config):
    controller, outcome, elapsed = _pushed_recovery(200.0, config)
    assert outcome == "stable:", outcome
    assert 0.5 < elapsed < config.timeout_s
    assert controller.t == pytest.approx(3.0 + elapsed)
    _, outcome, _ = _pushed_recovery(1000.0, config)
    assert outcome.startswith("failed:fell"), outcome


def test_the_step_strategy_catches_a_pushed_walk_that_falls_without_it(shared_motions, twist2_policy):
    """GMT walk, 250 N backwards for 0.2 s: TWIST2 alone falls; warned, the step recovery makes it stable
    (every warned push of 225-250 N within 10 deg of it was caught); at 1000 N the recovery fails."""
    ref = reference(shared_motions, GMT_WALK)
    push = Push(250.0, 180.0, 1.0, 0.2)
    alone = pushed_episode(ref, make_tracker("twist2"), push)
    assert alone["fall_time"] is not None and alone["warned"] is not None, alone
    controller = RecoveryController()
    caught = pushed_episode(ref, make_tracker("twist2"), push, recovery=controller)
    assert caught["warned"]["issued"] == alone["warned"]["issued"]
    recovery = caught["warned"]["recovery"]
    assert recovery["state"] == "stable" and recovery["reason"] == "", recovery
    too_strong = pushed_episode(ref, make_tracker("twist2"), Push(1000.0, 180.0, 1.0, 0.2), recovery=controller)
    assert too_strong["warned"]["recovery"]["state"] == "failed", too_strong["warned"]
    assert too_strong["warned"]["recovery"]["reason"].startswith("fell"), too_strong["warned"]
    rates = summary([caught, too_strong], DEFAULT_RECOVERY)
    assert (rates["predicted"], rates["caught"], rates["catch_rate"]) == (2, 1, 0.5)
    assert rates["per_force"]["250"]["caught"] == 1 and rates["per_force"]["1000"]["caught"] == 0


def test_measured_state_round_trips():
    scene, d = _standing_twist2()
    s = measured_state(scene, d)
    back = MeasuredState.from_dict(s.to_dict())
    assert np.allclose(back.joint_pos, s.joint_pos) and back.joint_names == s.joint_names


def test_the_interrupted_skill_is_retried_once_then_skipped(wave):
    from skillmotion_runner.records import Segment
    from skillmotion_runner.recovery.state import PlanProgress, current_skill

    n = wave.trajectory.num_frames
    segs = (Segment(name="wave", kind="skill", start_frame=0, end_frame=30),
            Segment(name="seam into walk", kind="seam", start_frame=30, end_frame=45),
            Segment(name="walk", kind="skill", start_frame=45, end_frame=n))
    ref = Reference(wave.trajectory, "composed", segs)
    assert [current_skill(ref, t) for t in (0.5, 1.2, 2.0, 9.0)] == [0, 1, 1, 1]
    progress = PlanProgress(["wave", "walk", "squat"])
    assert progress.remaining(ref, 2.0) == ["walk", "squat"]  # interrupted in the walk: retried
    assert progress.remaining(ref, 0.2) == ["squat"]  # the retried walk fails again: skipped
    assert progress.remaining(ref, 0.2) == ["squat"] and progress.remaining(ref, 0.2) == []


def test_loco_warm_start_continues_from_a_hand_over():
    """The public warm start: LOCO's last action is what commands the given PD targets, with its own
    action scale; a phase starts it walking there, and its first observation carries both."""
    from skillmotion_runner.stepping import proprio_of
    from skillmotion_runner.trackers.holosoma import HolosomaLocoTracker

    scene, d = _standing_twist2()
    loco = make_tracker("holosoma-loco")
    assert isinstance(loco, HolosomaLocoTracker)
    proprio = proprio_of(scene, d)
    loco.reset(standing_reference(measured_state(scene, d)), proprio)
    assert not loco.last_action.any() and not loco.walking
    target = np.asarray(loco.spec.default_pose) + 0.05
    loco.warm_start(last_target=target, phase=np.array([1.0, 1.0 + np.pi]))
    assert np.allclose(loco.default + loco.action_scale * loco.last_action, target)
    assert loco.walking and np.allclose(loco.phase, [1.0, 1.0 + np.pi])
    obs, _ = loco.observe(0.0, proprio)
    assert np.allclose(obs[:29], loco.last_action)


def test_recorded_signs_judged_again_warn_where_the_live_predictor_did(shared_motions, twist2_policy):
    """Calibration judges recorded values again (skillmotion_runner.recovery.predict.first_warning): under the live
    thresholds it warns at the step the predictor did; higher thresholds warn later or not at all."""
    from fall_calibration import scaled

    from skillmotion_runner.recovery.predict import first_warning

    ref = reference(shared_motions, WALK)
    ep = pushed_episode(ref, make_tracker("twist2"), Push(700.0, 0.0, 1.0, 0.2), with_series=True)
    cols, rows = ep["series"]["columns"], ep["series"]["rows"]
    series = [dict(zip(cols[1:], row[1:])) for row in rows]
    k = first_warning(series, DEFAULT_PREDICTOR)
    assert k is not None and rows[k][0] == pytest.approx(ep["warned"]["issued"])
    later = first_warning(series, scaled(DEFAULT_PREDICTOR, 3.0))
    assert later is None or later >= k
    assert first_warning(series, replace(DEFAULT_PREDICTOR, persist_steps=len(series) + 1)) is None


def test_a_confirmation_rule_takes_over_where_the_condition_agrees_or_the_prediction_held():
    """first_takeover on recorded values: a sign from step 2 on, the fall condition from step 9; the
    predictor alone takes over when the sign has persisted (step 6), the condition rule at step 9, a
    0.1 s hold at step 11; the rule round-trips, and a bad field is refused."""
    from skillmotion_runner.recovery.config import DEFAULT_CONFIRM, PREDICTOR_ONLY, ConfirmRule
    from skillmotion_runner.recovery.predict import first_takeover, first_warning

    calm = {"height_drop_m": 0.0, "tilt_excess_rad": 0.0, "angmom": 0.0, "unsupported_s": 0.0}
    series = [dict(calm, angmom=20.0 if k >= 2 else 0.0, condition=float(k >= 9)) for k in range(20)]
    assert first_takeover(series, DEFAULT_PREDICTOR, PREDICTOR_ONLY, 0.02) == first_warning(series, DEFAULT_PREDICTOR) == 6
    assert first_takeover(series, DEFAULT_PREDICTOR, DEFAULT_CONFIRM, 0.02) == 9
    assert first_takeover(series, DEFAULT_PREDICTOR, ConfirmRule(by_condition=False, hold_s=0.1), 0.02) == 11
    no_condition = [dict(v, condition=0.0) for v in series]
    assert first_takeover(no_condition, DEFAULT_PREDICTOR, DEFAULT_CONFIRM, 0.02) is None
    for rule in (DEFAULT_CONFIRM, PREDICTOR_ONLY):
        assert ConfirmRule.from_dict(json.loads(json.dumps(rule.to_dict()))) == rule
    with pytest.raises(ValueError, match="hold_s"):
        ConfirmRule.from_dict({"hold_s": -1})
    with pytest.raises(ValueError, match="unknown field 'hold'"):
        ConfirmRule.from_dict({"hold": 1})
