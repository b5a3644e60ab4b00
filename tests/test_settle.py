"""Settling recovery (skillmotion_runner.recovery.controllers.settle): the settle reference, the standing height
from the model, and TWIST2 itself bringing a moving robot to a stand in MuJoCo."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from skillmotion_io.ingest.convert_job import SourceFile, convert_file
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.execute import advance
from skillmotion_runner.jobs import tracker_for
from skillmotion_runner.recovery.config import RecoveryConfig
from skillmotion_runner.recovery.controllers import make_controller
from skillmotion_runner.recovery.controllers.auto import ChoosingController
from skillmotion_runner.recovery.controllers.loco import RecoveryController
from skillmotion_runner.recovery.controllers.settle import (
    SettleController,
    SettleReference,
    smoothstep5,
    standing_height,
)
from skillmotion_runner.recovery.predict import judge
from skillmotion_runner.recovery.state import measured_state
from skillmotion_runner.reference import Reference
from skillmotion_runner.scene import build_scene
from skillmotion_runner.stepping import Episode
from skillmotion_runner.trackers.twist2 import TWIST2_SPEC

WALK = "gmt/motions/walk_stand.pkl"


def test_the_smoothstep_starts_and_ends_at_rest():
    assert smoothstep5(0.0) == 0.0 and smoothstep5(1.0) == 1.0 and smoothstep5(-1) == 0.0 and smoothstep5(2) == 1.0
    h = 1e-6
    for s in (0.0, 1.0):
        assert abs(smoothstep5(s + h) - smoothstep5(s - h)) / (2 * h) < 1e-4
    assert smoothstep5(0.5) == pytest.approx(0.5)


def test_the_standing_height_puts_the_lowest_foot_on_the_floor():
    scene = build_scene(TWIST2_SPEC.scene_config())
    pose = np.asarray(TWIST2_SPEC.default_pose)
    z = standing_height(scene, pose)
    assert 0.7 < z < 0.8  # the G1's pelvis, knees bent 0.4 rad
    m, d = scene.model, mujoco.MjData(scene.model)
    d.qpos[:] = m.qpos0
    d.qpos[2], d.qpos[scene.joint_qpos] = z, pose
    mujoco.mj_forward(m, d)
    floor_contacts = [c for c in d.contact[:d.ncon] if "_foot" in (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM,
                                                                                      c.geom2) or "")
                      or "_foot" in (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, c.geom1) or "")]
    assert floor_contacts and min(c.dist for c in floor_contacts) == pytest.approx(0.0, abs=1e-6)


def test_the_settle_reference_blends_from_the_measured_pose_to_the_stand():
    scene = build_scene(TWIST2_SPEC.scene_config())
    d = mujoco.MjData(scene.model)
    d.qpos[:] = scene.model.qpos0
    d.qpos[0:3] = (1.0, 2.0, 0.6)
    d.qpos[3:7] = (np.cos(0.6), 0.0, 0.0, np.sin(0.6))  # yaw 1.2 rad
    d.qpos[scene.joint_qpos] = 0.3
    mujoco.mj_forward(scene.model, d)
    state = measured_state(scene, d)
    pose = np.asarray(TWIST2_SPEC.default_pose)
    ref = SettleReference(state, pose, 0.76, settle_s=0.4)
    start, mid, end = ref.at(0.0), ref.at(0.2), ref.at(5.0)
    assert np.allclose(start.joint_pos, 0.3) and np.allclose(end.joint_pos, pose)
    assert np.allclose(mid.joint_pos, 0.3 + 0.5 * (pose - 0.3))
    assert start.root_pos[2] == pytest.approx(0.6) and end.root_pos[2] == pytest.approx(0.76)
    assert np.allclose(end.root_pos[:2], (1.0, 2.0)) and np.allclose(end.root_quat, d.qpos[3:7])
    assert not np.any(end.root_lin_vel) and not np.any(end.root_ang_vel) and not np.any(mid.joint_vel)


def test_twist2_settles_a_walking_robot_to_a_stand_and_says_so_only_after_the_blend(shared_motions, twist2_policy):
    """A real walk cut at 1.5 s: TWIST2, reset on the settle reference, stops the robot; the status is
    ``stable`` once the stability rule has held, never before ``settle_s``; the physics is the episode's."""
    res = convert_file(SourceFile(path=shared_motions / WALK, dataset="gmt", licence=None, explicit=True))
    assert res.error is None, res.error
    reference = Reference.of_asset(res.assets[0])
    tracker = tracker_for("twist2").fork()
    ep = Episode(reference, tracker.spec, EpisodeConfig())
    tracker.reset(reference, ep.observation)
    while ep.t < 1.5:
        advance(ep, tracker)
    timestep = ep.model.opt.timestep
    config = RecoveryConfig(settle_s=0.6)
    ctl = make_controller(config)
    assert isinstance(ctl, SettleController) and ctl.kind == "tracker"
    ctl.takeover(ep.scene, ep.data, ep.t, ep.spec, tracker=tracker, ref_state=ep.ref)
    status = ctl.run()
    assert status.state == "stable", status
    assert status.elapsed_s >= config.settle_s and status.stable_s >= config.hold_s
    assert ep.model.opt.timestep == timestep and ctl.tracker is tracker
    after = ctl.hand_back()
    assert np.abs(after.joint_pos - np.asarray(TWIST2_SPEC.default_pose)).mean() < 0.1
    assert np.linalg.norm(after.root_lin_vel[:2]) < config.max_lin_speed


def test_settling_needs_the_tracker_in_control():
    scene = build_scene(TWIST2_SPEC.scene_config())
    with pytest.raises(ValueError, match="tracker in control"):
        SettleController().takeover(scene, mujoco.MjData(scene.model), 0.0, TWIST2_SPEC)


def test_the_controllers_by_name_and_the_auto_choice_by_drift():
    assert type(make_controller(RecoveryConfig(controller="loco"))) is RecoveryController
    auto = make_controller(RecoveryConfig(controller="auto"))
    assert isinstance(auto, ChoosingController)
    with pytest.raises(ValueError, match="controller"):
        RecoveryConfig(controller="ballet")
    assert RecoveryConfig.from_dict({"controller": "auto", "step_above_m_s": 1}).step_above_m_s == 1.0


def test_a_robot_more_upright_than_a_swinging_reference_or_hardly_rotating_is_no_angular_momentum_alarm():
    """The angular-momentum sign counts only when the robot itself rotates (``own_angmom_min``) and is
    tilted at least as far as the reference (``angmom_tilt_excess_min``)."""
    from skillmotion_runner.recovery.config import DEFAULT_PREDICTOR as cfg

    falling = {"height_drop_m": 0.0, "tilt_excess_rad": 0.05, "angmom": 9.0, "angmom_abs": 6.0, "unsupported_s": 0.0}
    assert judge(falling, cfg).startswith("angular momentum")
    assert judge({**falling, "angmom_abs": cfg.own_angmom_min - 0.5}, cfg) is None
    assert judge({**falling, "tilt_excess_rad": -0.15}, cfg) is None
