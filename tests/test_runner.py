"""The MuJoCo runner: scene, reference sampling, trackers on real clips, falls, determinism."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from skillmotion_io.ingest.convert_job import SourceFile, convert_file
from skillmotion_io.model import SkillAsset
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.execute import initial_state, run_episode
from skillmotion_runner.falls import PERSIST_STEPS, FallDetector, Touch
from skillmotion_runner.g1_constants import JOINT_NAMES
from skillmotion_runner.reference import Reference
from skillmotion_runner.scene import build_scene
from skillmotion_runner.trackers import make_tracker
from skillmotion_runner.trackers.declarative import DeclarativeTracker
from skillmotion_runner.trackers.twist2 import TWIST2_SPEC

SPEC_DIR = Path(__file__).resolve().parents[1] / "runner" / "trackers" / "specs"


def converted(shared: Path, rel: str) -> SkillAsset:
    path = shared / rel
    result = convert_file(SourceFile(path=path, dataset=rel.split("/")[0], licence=None, explicit=True))
    assert result.error is None, result.error
    return result.assets[0]


@pytest.fixture(scope="module")
def walk8(request) -> SkillAsset:
    shared = request.getfixturevalue("shared_motions")
    return converted(shared, "twist2/example_motions/0807_yanjie_walk_008.pkl")


def test_scene_carries_the_trackers_physics():
    scene = build_scene(TWIST2_SPEC.scene_config())
    m = scene.model
    assert m.nu == len(JOINT_NAMES) == 29
    assert m.opt.timestep == pytest.approx(0.001)
    for i, name in enumerate(JOINT_NAMES):
        act = m.actuator(name)
        assert act.forcerange[1] == pytest.approx(TWIST2_SPEC.effort_limit[i])
        assert act.gainprm[0] == pytest.approx(TWIST2_SPEC.kp[i])
        assert act.biasprm[2] == pytest.approx(-TWIST2_SPEC.kd[i])
    assert m.dof_armature[m.joint("left_wrist_yaw_joint").dofadr[0]] == pytest.approx(0.00425)
    assert m.dof_armature[m.joint("waist_pitch_joint").dofadr[0]] == pytest.approx(0.0103)
    assert m.actuator("left_hip_roll_joint").forcerange[1] == pytest.approx(0.9 * 139)
    assert scene.floor_geom >= 0


def test_pd_actuators_apply_the_pd_law():
    scene = build_scene(TWIST2_SPEC.scene_config())
    d = scene.new_data()
    d.qpos[2] = 1.0
    mujoco.mj_forward(scene.model, d)
    d.ctrl[:] = 0.1
    mujoco.mj_forward(scene.model, d)
    kp = np.array(TWIST2_SPEC.kp)
    q = d.qpos[scene.joint_qpos]
    expected = np.clip(kp * (0.1 - q), -np.array(TWIST2_SPEC.effort_limit), TWIST2_SPEC.effort_limit)
    assert np.allclose(d.actuator_force, expected)


def test_reference_samples_frames_and_interpolates(walk):
    ref = Reference(walk.trajectory, walk.id)
    traj = walk.trajectory
    for k in (0, 7, traj.num_frames - 1):
        s = ref.at(k / traj.fps)
        assert np.allclose(s.joint_pos, traj.joint_pos[k])
        assert np.allclose(s.root_pos, traj.root_pos[k])
    mid = ref.at(7.5 / traj.fps)
    assert np.allclose(mid.joint_pos, 0.5 * (traj.joint_pos[7] + traj.joint_pos[8]))
    assert np.linalg.norm(mid.root_quat) == pytest.approx(1.0)
    after = ref.at(traj.duration_s + 1.0)
    assert np.allclose(after.joint_pos, traj.joint_pos[-1]) and not after.joint_vel.any()


def test_a_fall_is_a_condition_that_persists():
    det = FallDetector(control_dt=0.02)
    for k in range(PERSIST_STEPS - 1):
        assert det.update(k * 0.02, "pelvis low") is None
    assert det.update(1.0, None) is None  # one good step resets the count
    for k in range(PERSIST_STEPS - 1):
        assert det.update(2.0 + k * 0.02, "pelvis low") is None
    assert det.update(3.0, "pelvis low") == (2.0, "pelvis low")
    assert det.condition(0.2, 0.7) is not None
    assert det.condition(0.35, 0.7) is not None  # low while the reference stands
    assert det.condition(0.35, 0.35) is None  # low because the reference crouches
    assert det.condition(0.7, 0.7, (Touch("torso_link", "torso_collision"),)) == "torso_link touches the floor"


def test_initial_state_starts_just_above_the_floor(wave):
    scene = build_scene(TWIST2_SPEC.scene_config())
    d = scene.new_data()
    initial_state(scene, d, Reference(wave.trajectory, wave.id), np.random.default_rng(0), 0.0)
    from skillmotion_io.kinematics import CollisionGeometry

    low = CollisionGeometry(scene.model, exclude=(scene.floor_geom,)).lowest_z(d).min()
    assert low == pytest.approx(0.001, abs=1e-6)
    assert not d.qvel.any()


@pytest.mark.slow
def test_twist2_tracks_a_real_walk_and_pd_does_not(walk8, twist2_policy):
    ref = Reference(walk8.trajectory, walk8.id)
    rec = run_episode(ref, make_tracker("twist2"))
    assert rec.success, rec.fall_cause
    assert rec.fall_time is None and rec.duration_s == pytest.approx(ref.duration_s, abs=0.02)
    assert rec.mean_joint_error < 0.12  # measured 0.095 rad
    assert rec.segments[0].completed
    pd = run_episode(ref, make_tracker("pd"))
    assert not pd.success and pd.fall_time is not None and pd.fall_time < 3.0
    assert pd.segments[0].completed is False


@pytest.mark.slow
def test_same_seed_gives_identical_records(walk8, twist2_policy):
    ref = Reference(walk8.trajectory, walk8.id)
    tracker = make_tracker("twist2")

    def record(seed: int) -> dict:
        d = run_episode(ref, tracker, EpisodeConfig(seed=seed, joint_noise_rad=0.02, extra_time_s=0.0)).to_dict()
        d.pop("wall_s")
        return d

    first = record(3)
    assert record(3) == first
    assert record(4)["mean_joint_error"] != first["mean_joint_error"]


def test_kinematic_tracker_replays_the_reference_exactly(wave):
    rec = run_episode(Reference(wave.trajectory, wave.id), make_tracker("kinematic"))
    assert rec.success and rec.mean_joint_error == pytest.approx(0.0, abs=1e-12)


def test_non_finite_reference_ends_the_episode_as_a_failure(wave):
    q = np.asarray(wave.trajectory.joint_pos).copy()
    q[30:, 3] = np.nan
    ref = Reference(wave.trajectory.with_arrays(joint_pos=q), "nan")
    rec = run_episode(ref, make_tracker("pd"))
    assert not rec.success
    assert "non-finite" in rec.fall_cause
    assert [e.kind for e in rec.events][-1] == "physics_failure"
    assert rec.fall_time == pytest.approx(29 / 30, abs=0.03)


def test_declarative_spec_reproduces_twist2(walk8, twist2_policy):
    ref = Reference(walk8.trajectory, walk8.id)
    a, b = make_tracker("twist2"), DeclarativeTracker(SPEC_DIR / "twist2.json")
    scene = build_scene(TWIST2_SPEC.scene_config())
    d = scene.new_data()
    initial_state(scene, d, ref, np.random.default_rng(0), 0.02)
    from skillmotion_runner.execute import proprio_of

    p = proprio_of(scene, d)
    a.reset(ref, p)
    b.reset(ref, p)
    for k in range(12):  # past the 10-frame history
        obs_a, _ = a.observation(k * 0.02, p)
        obs_b, _ = b.observation(k * 0.02, p)
        assert obs_a.shape == obs_b.shape == (1432,)
        assert np.array_equal(obs_a, obs_b)
        ta, _ = a.act(k * 0.02, p)
        tb, _ = b.act(k * 0.02, p)
        assert np.array_equal(ta, tb)
        d.ctrl[:] = ta
        mujoco.mj_step(scene.model, d, nstep=20)
        p = proprio_of(scene, d)


def test_twist2_observation_zeroes_ankle_velocities(walk8, twist2_policy):
    tracker = make_tracker("twist2")
    ref = Reference(walk8.trajectory, walk8.id)
    scene = build_scene(TWIST2_SPEC.scene_config())
    d = scene.new_data()
    initial_state(scene, d, ref, np.random.default_rng(0), 0.0)
    from skillmotion_runner.execute import proprio_of

    p = proprio_of(scene, d)
    p = dataclasses.replace(p, qd=np.ones(29))
    tracker.reset(ref, p)
    obs, cur = tracker.observation(0.0, p)
    qd_slots = cur[35 + 5 + 29: 35 + 5 + 58]
    assert np.all(qd_slots[[4, 5, 10, 11]] == 0.0) and np.all(np.delete(qd_slots, [4, 5, 10, 11]) == 0.05)
    assert len(obs) == 127 * 11 + 35


@pytest.mark.parametrize("name", ["holosoma-wbt-ppo", "holosoma-loco"])
def test_holosoma_trackers_follow_a_squat_and_stand(name, shared_motions):
    asset = converted(shared_motions, "gmt/motions/squat.pkl")
    rec = run_episode(Reference(asset.trajectory, asset.id), make_tracker(name))
    assert rec.success, rec.fall_cause
    assert rec.mean_joint_error < (0.25 if name == "holosoma-wbt-ppo" else 0.5)


def test_an_episode_can_start_from_a_given_state(wave):
    ref = Reference(wave.trajectory, wave.id)
    scene = build_scene(TWIST2_SPEC.scene_config())
    d = scene.new_data()
    initial_state(scene, d, ref, np.random.default_rng(0), 0.0)
    start = d.qpos.copy()
    start[0] += 0.5  # half a metre further along x
    rec = run_episode(ref, make_tracker("kinematic"), EpisodeConfig(initial_qpos=tuple(start)))
    assert rec.success
    pd = run_episode(ref, make_tracker("pd"), EpisodeConfig(initial_qpos=tuple(start)))
    assert pd.root_drift_m > 0.3  # it started 0.5 m from the reference's root
