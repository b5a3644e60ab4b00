"""holosoma G1 policies (Apache-2.0, PyPI wheel holosoma-inference==0.1.3): whole-body
tracking (WBT, PPO and FastSAC) and velocity-command walking (LOCO).

Conventions read from the holosoma code and ONNX metadata, each ablated in MuJoCo
(getting any one wrong makes the robot fall): joint order from the ONNX ``dof_names``
(asserted); kp and kd from the ONNX metadata; physics dt 0.005 s with decimation 4
(50 Hz); observation terms in alphabetical order of their names, history 1, clipped
to +-100; armature kp / (2 pi 10 Hz)^2, the motor model the gains were derived from.
With them, LOCO stands 20 s without falling and reaches 0.39-0.41 m/s on a 0.5 m/s
command, and WBT (PPO) tracks its own dance in 5 of 5 seeds (mean joint error
0.104 rad) but falls on kicks and jumps.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np

from skillmotion_io import rotations
from skillmotion_runner.g1_constants import EFFORT_LIMIT, JOINT_NAMES, per_joint
from skillmotion_runner.reference import Reference
from skillmotion_runner.trackers.base import PolicyInput, PolicyTracker, Proprio, TrackerSpec
from skillmotion_runner.trackers.onnx_policy import OnnxPolicy

PACKAGE = "holosoma-inference"
POLICY_FILES = {
    "holosoma-wbt-ppo": "holosoma_inference/models/wbt/ppo_g1_29dof_dancing.onnx",
    "holosoma-wbt-fastsac": "holosoma_inference/models/wbt/fastsac_g1_29dof_dancing.onnx",
    "holosoma-loco": "holosoma_inference/models/loco/g1_29dof/ppo_g1_29dof.onnx",
    "holosoma-loco-fastsac": "holosoma_inference/models/loco/g1_29dof/fastsac_g1_29dof.onnx",
}
DEFAULT_POSE = per_joint((-0.312, 0, 0, 0.669, -0.363, 0), (0, 0, 0), (0.2, 0.2, 0, 0.6, 0, 0, 0),
                         (0.2, -0.2, 0, 0.6, 0, 0, 0))
NATURAL_FREQ_RAD = 2 * np.pi * 10.0
OBS_CLIP = 100.0
ANCHOR_BODY = "torso_link"


def _policy(name: str, path: Path | None) -> OnnxPolicy:
    from skillmotion_io.assets import asset_path

    policy = OnnxPolicy(path or asset_path(PACKAGE, POLICY_FILES[name]))
    names = tuple(json.loads(policy.metadata["dof_names"]))
    if names != JOINT_NAMES:
        raise ValueError(f"{name}: policy joint order {names[:3]}... differs from the G1 order")
    return policy


def _spec(name: str, policy: OnnxPolicy, description: str, **extra: object) -> TrackerSpec:
    kp = np.array(json.loads(policy.metadata["kp"]), dtype=np.float64)
    kd = np.array(json.loads(policy.metadata["kd"]), dtype=np.float64)
    return TrackerSpec(name=name, description=description, control_dt=0.02, decimation=4, kp=tuple(kp), kd=tuple(kd),
                       effort_limit=tuple(EFFORT_LIMIT), default_pose=tuple(DEFAULT_POSE),
                       armature=tuple(kp / NATURAL_FREQ_RAD**2), version="0.1.3", extra=dict(extra))


def _remove_yaw(q: np.ndarray, yaw0: float) -> np.ndarray:
    return rotations.quat_mul(rotations.yaw_quat(-yaw0), q)


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, q)
    return m.reshape(3, 3)


class HolosomaWbtTracker(PolicyTracker):
    """Whole-body tracking: the reference goes in through obs[90:148] and the anchor error obs[148:154].

    The policy embeds its own 131 s dance (indexed by ``time_step``), but its actions do
    not depend on it: any reference can be fed through the observation.
    """

    def __init__(self, name: str = "holosoma-wbt-ppo", policy_path: Path | None = None) -> None:
        self.policy = _policy(name, policy_path)
        self.spec = _spec(name, self.policy, f"holosoma whole-body tracking ({name.rsplit('-', 1)[1]}, ONNX)",
                          policy_file=POLICY_FILES[name].rsplit("/", 1)[1])
        kp, effort = np.array(self.spec.kp), np.array(self.spec.effort_limit)
        self.action_scale = 0.25 * effort / kp if name.endswith("ppo") else np.ones(len(kp))
        self.default = np.array(self.spec.default_pose)
        self._fk_model: mujoco.MjModel | None = None

    def _ref_torso_quat(self, ref_root_pos: np.ndarray, ref_root_quat: np.ndarray, ref_q: np.ndarray) -> np.ndarray:
        if self._fk_model is None:
            from skillmotion_io.kinematics import mujoco_kinematics_for

            kin = mujoco_kinematics_for("unitree_g1_29dof")
            self._fk_model, self._fk_data = kin.model, mujoco.MjData(kin.model)
            self._fk_qpos = np.array([kin.joint_qpos[n] for n in JOINT_NAMES])
            self._fk_torso = mujoco.mj_name2id(kin.model, mujoco.mjtObj.mjOBJ_BODY, ANCHOR_BODY)
        d = self._fk_data
        d.qpos[0:3], d.qpos[3:7], d.qpos[self._fk_qpos] = ref_root_pos, ref_root_quat, ref_q
        mujoco.mj_kinematics(self._fk_model, d)
        return d.xquat[self._fk_torso].copy()

    def reset(self, reference: Reference, proprio: Proprio) -> None:
        self.reference = reference
        self.last_action = np.zeros(len(self.default))
        self.step = 0
        r = reference.at(0.0)
        self.ref_yaw0 = float(rotations.yaw(self._ref_torso_quat(r.root_pos, r.root_quat, r.joint_pos)))
        self.robot_yaw0 = float(rotations.yaw(proprio.torso_quat))

    def observe(self, t: float, proprio: Proprio) -> PolicyInput:
        r = self.reference.at(t)
        q_ref = _remove_yaw(self._ref_torso_quat(r.root_pos, r.root_quat, r.joint_pos), self.ref_yaw0)
        q_rob = _remove_yaw(proprio.torso_quat, self.robot_yaw0)
        rel = _quat_to_matrix(rotations.quat_mul(rotations.quat_conj(q_rob), q_ref))
        obs = np.concatenate([self.last_action, proprio.root_ang_vel_body, proprio.q - self.default, proprio.qd,
                              r.joint_pos, r.joint_vel, rel[:, :2].reshape(-1)])
        return np.clip(obs, -OBS_CLIP, OBS_CLIP), {"time_step": np.array([[float(self.step)]])}

    def finish(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.step += 1
        self.last_action = action
        return self.default + action * self.action_scale, action


LOCO_STAND_EPS = 0.05  # |command| below this (m/s, rad/s) means stand: the gait phase is held
LOCO_COMMAND_LIMIT = np.array([1.0, 1.0, 1.0])  # vx, vy (m/s), yaw rate (rad/s)
LOCO_ACTION_SCALE = 0.25  # PD target = default pose + 0.25 x action
LOCO_START_PHASE = (0.0, np.pi)  # (left, right): LOCO's own start swings the right foot first


class HolosomaLocoTracker(PolicyTracker):
    """Velocity-command walking; the reference adapter turns the reference root's motion
    into (vx, vy, yaw rate) commands in its heading frame. Only the root is tracked."""

    def __init__(self, name: str = "holosoma-loco", policy_path: Path | None = None) -> None:
        self.policy = _policy(name, policy_path)
        self.spec = _spec(name, self.policy, "holosoma velocity-command walking (ONNX); follows the root only",
                          policy_file=POLICY_FILES[name].rsplit("/", 1)[1])
        self.default = np.array(self.spec.default_pose)

    def command(self, t: float) -> np.ndarray:
        r = self.reference.at(t)
        heading = rotations.yaw_quat(float(rotations.yaw(r.root_quat)))
        v = rotations.quat_rotate_inverse(heading, r.root_lin_vel)
        return np.clip(np.array([v[0], v[1], r.root_ang_vel[2]]), -LOCO_COMMAND_LIMIT, LOCO_COMMAND_LIMIT)

    action_scale = LOCO_ACTION_SCALE

    def reset(self, reference: Reference, proprio: Proprio) -> None:
        self.reference = reference
        self.last_action = np.zeros(len(self.default))
        self.phase = np.array(LOCO_START_PHASE)
        self.walking = False

    def warm_start(self, *, last_target: np.ndarray | None = None, phase: np.ndarray | None = None) -> None:
        """After ``reset``, continue from a hand-over instead of from rest: ``last_target`` fills the
        policy's one step of history (its last action) as if it had commanded those PD targets;
        ``phase`` (left, right, rad) starts it walking at that gait phase (reset's start: standing)."""
        if last_target is not None:
            self.last_action = (np.asarray(last_target, dtype=np.float64) - self.default) / self.action_scale
        if phase is not None:
            self.phase = np.mod(np.asarray(phase, dtype=np.float64), 2 * np.pi)
            self.walking = True

    def observe(self, t: float, proprio: Proprio) -> PolicyInput:
        cmd = self.command(t)
        moving = bool(np.abs(cmd).max() > LOCO_STAND_EPS)
        if moving and not self.walking:
            self.phase = np.array(LOCO_START_PHASE)
        self.walking = moving
        phase = self.phase if moving else np.array([np.pi, np.pi])
        gravity = rotations.quat_rotate_inverse(proprio.root_quat, np.array([0.0, 0.0, -1.0]))
        obs = np.concatenate([self.last_action, proprio.root_ang_vel_body * 0.25, [cmd[2]], cmd[:2], np.cos(phase),
                              proprio.q - self.default, proprio.qd * 0.05, gravity, np.sin(phase)])
        self._moving = moving
        return np.clip(obs, -OBS_CLIP, OBS_CLIP), {}

    def finish(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._moving:
            self.phase = np.mod(self.phase + 2 * np.pi * self.spec.control_dt, 2 * np.pi)
        self.last_action = action
        return self.default + self.action_scale * action, action
