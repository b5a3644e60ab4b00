"""Unitree G1 29-DoF constants the trackers were trained with.

The values were read from the policies' training code and ONNX metadata and confirmed in
MuJoCo. The armature matters: the MJCF lacks it on waist_pitch and the wrists, and without
the training values the wrist PD is unstable.

Joint order is the standard Unitree order, which is also the profile's and the MJCF's.
Values per joint are given per leg / waist / per arm and expanded here once.
"""

from __future__ import annotations

import numpy as np

from skillmotion_io.embodiment_profiles import get_profile

PROFILE = "unitree_g1_29dof"
JOINT_NAMES: tuple[str, ...] = get_profile(PROFILE).joint_names
NUM_JOINTS = len(JOINT_NAMES)
FOOT_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link")
# bodies allowed to touch the floor without that being a fall (feet always; knees and hips briefly)
FOOT_CONTACT_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link", "left_ankle_pitch_link",
                       "right_ankle_pitch_link")
BRIEF_CONTACT_BODIES = ("left_knee_link", "right_knee_link", "left_hip_pitch_link", "right_hip_pitch_link",
                        "left_hip_roll_link", "right_hip_roll_link", "left_hip_yaw_link", "right_hip_yaw_link")


def per_joint(leg: tuple[float, ...], waist: tuple[float, ...], left_arm: tuple[float, ...],
              right_arm: tuple[float, ...] | None = None) -> np.ndarray:
    """29 values from one leg (used for both), the waist and the arms (right defaults to left)."""
    values = np.array([*leg, *leg, *waist, *left_arm, *(right_arm if right_arm is not None else left_arm)], dtype=np.float64)
    assert values.shape == (NUM_JOINTS,)
    return values


# URDF effort limits (N m): legs 88/139/88/139/50/50, waist 88/50/50, arms 25 x5 then 5/5
EFFORT_LIMIT = per_joint((88, 139, 88, 139, 50, 50), (88, 50, 50), (25, 25, 25, 25, 25, 5, 5))
# armature the policies were trained with (the MJCF lacks it on waist_pitch and the wrists)
ARMATURE = per_joint((0.0103, 0.0251, 0.0103, 0.0251, 0.003597, 0.003597), (0.0103,) * 3,
                     (0.003597,) * 5 + (0.00425, 0.00425))
