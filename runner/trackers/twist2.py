"""TWIST2 general motion tracker (ONNX, MIT), with conventions read from TWIST2's
training code and confirmed in MuJoCo. Each was ablated on 75 short clips, of which
the right conventions survive 72: ankle velocities not zeroed survive 0, the
quaternion read in the wrong order 7, action scale 0.25 2, a 100 Hz policy 57.

Observation (1432) = current (127) + 10 previous currents, oldest first (1270) +
future (35). current = reference block (35, at t + 0.02 s) + proprioception (92):
pelvis angular velocity (body) x 0.25, pelvis roll and pitch, q - default,
qd x 0.05 with the ankle slots at 0, last raw action. Reference block: root linear
velocity x, y in the reference root frame, root height, roll, pitch, yaw rate in
the root frame, 29 joint angles. Action: target = default + 0.5 clip(a, -10, 10).
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np

from skillmotion_io import rotations
from skillmotion_runner.g1_constants import EFFORT_LIMIT, per_joint
from skillmotion_runner.reference import Reference
from skillmotion_runner.trackers.base import PolicyInput, PolicyTracker, Proprio, TrackerSpec
from skillmotion_runner.trackers.onnx_policy import OnnxPolicy

TWIST2_SPEC = TrackerSpec(
    name="twist2", version="1017_20k", description="TWIST2 general motion tracker (ONNX, amazon-far/TWIST2, MIT)",
    control_dt=0.02, decimation=20,
    kp=tuple(per_joint((100, 100, 100, 150, 40, 40), (150, 150, 150), (40,) * 7)),
    kd=tuple(per_joint((2, 2, 2, 4, 2, 2), (4, 4, 4), (5,) * 7)),
    effort_limit=tuple(0.9 * EFFORT_LIMIT),
    default_pose=tuple(per_joint((-0.2, 0, 0, 0.4, -0.2, 0), (0, 0, 0), (0, 0.4, 0, 1.2, 0, 0, 0),
                                 (0, -0.4, 0, 1.2, 0, 0, 0))),
    extra={"policy": "twist2_1017_20k.onnx", "observation": "1432 = 127 x 11 + 35", "action_scale": 0.5},
)
ANKLE_SLOTS = np.array([4, 5, 10, 11])
HISTORY = 10
REF_LEAD_S = 0.02


def roll_pitch(quat_wxyz: np.ndarray) -> tuple[float, float]:
    w, x, y, z = quat_wxyz
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    return float(roll), float(pitch)


class Twist2Tracker(PolicyTracker):
    def __init__(self, policy_path: Path | None = None) -> None:
        from skillmotion_io.assets import asset_path

        self.spec = TWIST2_SPEC
        self.policy = OnnxPolicy(policy_path or asset_path("twist2"))
        self.default = np.array(TWIST2_SPEC.default_pose)
        self.reference: Reference | None = None
        self.history: deque[np.ndarray] = deque(maxlen=HISTORY)
        self.last_action = np.zeros(len(self.default))

    def reference_block(self, t: float) -> np.ndarray:
        assert self.reference is not None
        r = self.reference.at(t)
        v_local = rotations.quat_rotate_inverse(r.root_quat, r.root_lin_vel)
        w_local = rotations.quat_rotate_inverse(r.root_quat, r.root_ang_vel)
        roll, pitch = roll_pitch(r.root_quat)
        return np.concatenate([v_local[:2], [r.root_pos[2], roll, pitch, w_local[2]], r.joint_pos])

    def current(self, t: float, p: Proprio) -> np.ndarray:
        qd = p.qd * 0.05
        qd[ANKLE_SLOTS] = 0.0
        roll, pitch = roll_pitch(p.root_quat)
        return np.concatenate([self.reference_block(t + REF_LEAD_S), p.root_ang_vel_body * 0.25, [roll, pitch],
                               p.q - self.default, qd, self.last_action])

    def reset(self, reference: Reference, proprio: Proprio) -> None:
        self.reference = reference
        self.last_action = np.zeros(len(self.default))
        first = self.current(0.0, proprio)
        self.history = deque([first] * HISTORY, maxlen=HISTORY)

    def observation(self, t: float, proprio: Proprio) -> tuple[np.ndarray, np.ndarray]:
        """The 1432 inputs at time ``t`` and the current block (pushed to the history after acting)."""
        cur = self.current(t, proprio)
        return np.concatenate([cur, *self.history, self.reference_block(t)]), cur

    def observe(self, t: float, proprio: Proprio) -> PolicyInput:
        obs, self._current = self.observation(t, proprio)
        return obs, {}

    def finish(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.history.append(self._current)
        self.last_action = action
        return self.default + 0.5 * np.clip(action, -10.0, 10.0), action
