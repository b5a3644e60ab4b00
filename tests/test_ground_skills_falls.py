"""Falls in ground skills: a contact or a low pelvis the reference itself has is no fall."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from test_runner import converted

from skillmotion_io.kinematics import CollisionGeometry, kinematics_for
from skillmotion_io.motion.build import make_trajectory
from skillmotion_runner import falls
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.execute import ContactClassifier, run_episode
from skillmotion_runner.falls import PELVIS_LOW_M, REF_FLOOR_TOLERANCE_M, FallDetector, Touch, pelvis_limit_m
from skillmotion_runner.g1_constants import JOINT_NAMES, PROFILE
from skillmotion_runner.reference import Reference
from skillmotion_runner.scene import build_scene
from skillmotion_runner.trackers import make_tracker
from skillmotion_runner.trackers.twist2 import TWIST2_SPEC

CRAWL = "holosoma/g1_29dof/whole_body_tracking/motion_crawl_slope.npz"
FPS = 30.0
STAND, LIE = 0.0, -np.pi / 2  # root pitch: upright, on the back


def _on_floor(q: np.ndarray, pitch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root positions and quaternions (w,x,y,z) that put the pose's lowest geometry on z = 0 in every frame."""
    kin = kinematics_for(PROFILE)
    quat = np.stack([np.cos(pitch / 2), np.zeros_like(pitch), np.sin(pitch / 2), np.zeros_like(pitch)], axis=1)
    root = np.zeros((len(q), 3))
    low, _ = kin.sweep(kin.qpos(JOINT_NAMES, q, root, quat))
    root[:, 2] = -low.min(axis=1)
    return root, quat


def _reference(pitch: np.ndarray, name: str) -> Reference:
    """Straight joints, the root pitched as given, the body resting on the floor."""
    q = np.zeros((len(pitch), len(JOINT_NAMES)))
    root, quat = _on_floor(q, pitch)
    return Reference(make_trajectory(fps=FPS, joint_names=JOINT_NAMES, joint_pos=q, root_pos=root,
                                     root_quat_wxyz=quat), name)


def _lying_down(seconds: float = 4.0) -> Reference:
    """Standing 1 s, lying down on the back over 1.5 s, then lying."""
    t = np.arange(int(seconds * FPS) + 1) / FPS
    s = np.clip((t - 1.0) / 1.5, 0.0, 1.0)
    return _reference(STAND + (LIE - STAND) * (0.5 - 0.5 * np.cos(np.pi * s)), "lying_down")


def _still(pitch: float, seconds: float = 2.0) -> Reference:
    return _reference(np.full(int(seconds * FPS) + 1, pitch), f"still_{pitch:.2f}")


def _geoms_of(body: str) -> list[str]:
    kin = kinematics_for(PROFILE)
    m, g = kin.model, kin.geometry
    return [name for name, i in zip(g.geom_names, g.geom_ids) if m.body(int(m.geom_bodyid[i])).name == body]


def _lying_qpos() -> tuple[float, ...]:
    """The MuJoCo state of the robot lying on its back, 1 mm above the floor."""
    scene = build_scene(TWIST2_SPEC.scene_config())
    r = _still(LIE).at(0.0)
    qpos = scene.model.qpos0.copy()
    qpos[0:3], qpos[3:7], qpos[scene.joint_qpos] = r.root_pos, r.root_quat, r.joint_pos
    qpos[2] += 0.001
    return tuple(qpos)


# --- the condition ---------------------------------------------------------------------------------------------

def test_pelvis_limit_is_unchanged_for_standing_and_squatting_references():
    for ref_z in (0.45, 0.53, 0.6, 0.8):
        assert pelvis_limit_m(ref_z) == PELVIS_LOW_M
    assert pelvis_limit_m(0.35) == pytest.approx(0.15)
    assert pelvis_limit_m(0.1) < 0.0  # lying: no height is too low


def test_pelvis_rules_follow_the_reference():
    det = FallDetector(control_dt=0.02)
    assert det.condition(0.2, 0.78) == "pelvis at 0.20 m"  # standing reference: as before
    assert det.condition(0.35, 0.78) == "pelvis at 0.35 m while the reference is at 0.78 m"
    assert det.condition(0.24, 0.45) == "pelvis at 0.24 m"  # a deep crouch: as before
    assert det.condition(0.1, 0.12) is None  # lying like the reference
    assert det.condition(0.2, 0.35) is None  # crawling like the reference
    assert det.condition(0.12, 0.35) == "pelvis at 0.12 m while the reference is at 0.35 m"  # far below it


HAND = Touch("left_wrist_yaw_link", "left_hand_collision")
TORSO = Touch("torso_link", "torso_collision")
HEAD = Touch("torso_link", "head_collision")
KNEE = Touch("left_knee_link", "left_shin_collision")
BRACE = Touch("left_knee_link", "left_linkage_brace_collision")


def test_contacts_count_only_where_the_reference_is_off_the_floor():
    det = FallDetector(control_dt=0.02)
    hands_down = {HAND.geom: 0.01, TORSO.geom: 0.3}
    ref = lambda: hands_down  # noqa: E731
    assert det.condition(0.4, 0.4, (HAND,), ref_low_z=ref) is None
    assert det.condition(0.4, 0.4, (HAND, TORSO), ref_low_z=ref) == "torso_link touches the floor"
    assert det.condition(0.4, 0.4, (HEAD,), ref_low_z=ref) == "torso_link touches the floor"  # not in the mapping
    assert det.condition(0.4, 0.4, (HAND,)) == "left_wrist_yaw_link touches the floor"  # no reference: as before
    edge = {HAND.geom: REF_FLOOR_TOLERANCE_M}
    assert det.condition(0.4, 0.4, (HAND,), ref_low_z=lambda: edge) is None


def test_a_kneeling_reference_lets_the_knees_stay_down():
    kneeling, standing = (lambda: {KNEE.geom: 0.0}), (lambda: {KNEE.geom: 0.3, BRACE.geom: 0.04})
    det, other = FallDetector(control_dt=0.02), FallDetector(control_dt=0.02)
    for _ in range(100):  # 2 s of knee contact
        assert det.condition(0.5, 0.5, (), (KNEE,), ref_low_z=kneeling) is None
    # standing, the knee link's brace by the ankle is near the floor, but the knee is not: still a fall
    causes = [other.condition(0.5, 0.5, (), (KNEE,), ref_low_z=standing) for _ in range(100)]
    first = next(k for k, c in enumerate(causes) if c is not None)
    assert first in (24, 25) and causes[first] == "left_knee_link on the floor for over 0.5 s"  # 0.5 s, in floats


def test_reference_heights_are_asked_only_when_a_body_other_than_a_foot_is_down():
    def never() -> dict[str, float]:
        raise AssertionError("reference heights computed without a contact to judge")

    assert FallDetector(control_dt=0.02).condition(0.78, 0.78, (), (), ref_low_z=never) is None


# --- the reference's bodies near the floor ---------------------------------------------------------------------

def _scene_low_z(ref: Reference, frame: int) -> tuple[tuple[str, ...], np.ndarray]:
    """Each collision geom's lowest point at one reference frame, measured in the runner's own scene."""
    scene = build_scene(TWIST2_SPEC.scene_config())
    d = scene.new_data()
    geom = CollisionGeometry(scene.model, exclude=(scene.floor_geom,))
    r = ref.at(frame / ref.fps)
    d.qpos[0:3], d.qpos[3:7], d.qpos[scene.joint_qpos] = r.root_pos, r.root_quat, r.joint_pos
    mujoco.mj_kinematics(scene.model, d)
    return geom.geom_names, geom.lowest_z(d)


def test_reference_lowest_z_is_the_scenes_geometry_over_a_frame_and_the_next():
    ref = _lying_down()
    names, now = _scene_low_z(ref, 50)
    _, nxt = _scene_low_z(ref, 51)
    got = ref.lowest_z(50)
    assert tuple(got) == names
    np.testing.assert_allclose(list(got.values()), np.minimum(now, nxt), atol=1e-9)
    last = ref.lowest_z(ref.num_frames - 1)  # the last frame has no next
    np.testing.assert_allclose(list(last.values()), _scene_low_z(ref, ref.num_frames - 1)[1], atol=1e-9)
    assert ref.lowest_z(0)[TORSO.geom] > 0.5 and last[TORSO.geom] < 0.01


def test_classifier_names_every_body_on_the_floor():
    scene = build_scene(TWIST2_SPEC.scene_config())
    d = scene.new_data()
    d.qpos[:] = _lying_qpos()
    d.qpos[2] -= 0.02  # the pelvis rests 1.4 cm above the floor, the torso on it: both go into it
    mujoco.mj_forward(scene.model, d)
    feet, bad, brief = ContactClassifier(scene).classify(d)
    assert {TORSO, Touch("pelvis", "pelvis_collision")} <= set(bad)
    assert len(set(bad)) == len(bad) and not feet.any()
    assert all(t.body.endswith(("hip_roll_link", "hip_yaw_link", "knee_link")) for t in brief)


# --- episodes --------------------------------------------------------------------------------------------------

def test_kinematic_replay_of_lying_down_is_not_a_fall():
    ref = _lying_down()
    rec = run_episode(ref, make_tracker("kinematic"))
    assert rec.success, rec.fall_cause
    assert rec.duration_s == pytest.approx(ref.duration_s, abs=0.02)
    assert ref.at(rec.duration_s).root_pos[2] < 0.1  # it ended lying


def test_the_same_robot_lying_is_a_fall_only_against_a_standing_reference():
    # PD toward the same joint targets (straight) from the same lying state: the same robot motion
    config = EpisodeConfig(initial_qpos=_lying_qpos())
    lying = run_episode(_still(LIE), make_tracker("pd"), config)
    assert lying.success, lying.fall_cause
    standing = run_episode(_still(STAND), make_tracker("pd"), config)
    assert not standing.success
    assert standing.fall_time == pytest.approx(0.02) and standing.fall_cause.startswith("pelvis at 0.0")


def test_kinematic_replay_of_a_real_crawl_is_not_a_fall(shared_motions):
    asset = converted(shared_motions, CRAWL)
    ref = Reference(asset.trajectory, asset.id)
    hands = [ref.lowest_z(f)[HAND.geom] for f in range(ref.num_frames)]
    assert min(hands) < -0.05  # the reference puts (and pushes) the hands on the floor
    rec = run_episode(ref, make_tracker("kinematic"))
    assert rec.success, rec.fall_cause


def test_twist2_on_a_real_crawl_falls_only_for_what_the_reference_does_not_do(shared_motions, twist2_policy,
                                                                            monkeypatch):
    """TWIST2 does fall on this crawl (the clip was made on a slope; here the floor is flat, the hands
    push into it and the robot tips over), but not because its hands are on the floor where the
    reference's are: that is what the old rules called a fall (left wrist, at 5.04 s)."""
    asset = converted(shared_motions, CRAWL)
    ref = Reference(asset.trajectory, asset.id)
    referenced_contacts = []
    condition = FallDetector.condition

    def spy(self, pelvis_z, ref_pelvis_z, bad=(), brief=(), ref_low_z=None):
        if bad and ref_low_z is not None:
            low = ref_low_z()
            referenced_contacts.extend(t.body for t in bad if low.get(t.geom, np.inf) <= REF_FLOOR_TOLERANCE_M)
        return condition(self, pelvis_z, ref_pelvis_z, bad, brief, ref_low_z)

    monkeypatch.setattr(falls.FallDetector, "condition", spy)
    rec = run_episode(ref, make_tracker("twist2"))
    assert "left_wrist_yaw_link" in referenced_contacts  # the robot's hands met the floor where the reference's did
    assert not rec.success, "TWIST2 completed the crawl: the clip no longer shows the fall this test examines"
    frame = min(int(rec.fall_time * ref.fps), ref.num_frames - 1)
    cause = rec.fall_cause
    if cause.endswith("touches the floor") or "on the floor for over" in cause:
        low = ref.lowest_z(frame)  # none of that body's geoms is on the floor in the reference
        assert all(low[g] > REF_FLOOR_TOLERANCE_M for g in _geoms_of(cause.split()[0])), cause
    else:  # a pelvis far below the reference's (the cause rounds it to cm)
        assert cause.startswith("pelvis at "), cause
        assert float(cause.split()[2]) <= pelvis_limit_m(float(ref.at(rec.fall_time).root_pos[2])) + 0.005, cause
