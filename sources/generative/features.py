"""The model's per-frame representation of motion: what the diffusion model generates and is trained on.

The representation (:func:`encode_motion`, :func:`decode_motion`) is chosen so that
every sample is a valid root trajectory by construction: joint positions, root
height, roll and pitch are absolute, but the root's planar velocity (in the heading
frame) and yaw rate are rates, integrated from the origin facing +x. A window
therefore has no absolute position or heading to get wrong, and any window can be
generated wherever the robot stands. Sampling and training share this module.
"""

from __future__ import annotations

import numpy as np

from skillmotion_io.embodiment_profiles import CANONICAL_PROFILE, get_profile
from skillmotion_io.model import CANONICAL_FPS, Trajectory

NUM_JOINTS = 29
ROOT_FEATURES = ("root_height", "vx_heading", "vy_heading", "yaw_rate", "roll", "pitch")
FEATURE_NAMES = tuple(get_profile(CANONICAL_PROFILE).joint_names) + ROOT_FEATURES
NUM_FEATURES = len(FEATURE_NAMES)  # 35
H, VX, VY, WZ, ROLL, PITCH = range(NUM_JOINTS, NUM_FEATURES)


def _euler_zyx(quat_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Yaw, pitch, roll with q = Rz(yaw) Ry(pitch) Rx(roll) (the heading of ``rotations.yaw``)."""
    w, x, y, z = np.moveaxis(np.asarray(quat_wxyz, dtype=np.float64), -1, 0)
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    return yaw, pitch, roll


def _quat_zyx(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """w,x,y,z of Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=-1)


def encode_motion(joint_pos: np.ndarray, root_pos: np.ndarray, root_quat_wxyz: np.ndarray,
                  fps: float = CANONICAL_FPS) -> np.ndarray:
    """(T, 35) features of a motion: joints, root height, heading-frame planar velocity, yaw rate, roll, pitch.

    Rates are forward differences (frame t to t+1, the last frame repeats the one
    before), so :func:`decode_motion` inverts them exactly up to the start pose.
    """
    q = np.asarray(joint_pos, dtype=np.float64)
    pos = np.asarray(root_pos, dtype=np.float64)
    yaw, pitch, roll = _euler_zyx(root_quat_wxyz)
    T = q.shape[0]
    out = np.zeros((T, NUM_FEATURES))
    out[:, :NUM_JOINTS] = q
    out[:, H] = pos[:, 2]
    out[:, ROLL], out[:, PITCH] = roll, pitch
    if T >= 2:
        d = np.diff(pos[:, :2], axis=0) * fps
        c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
        out[:-1, VX] = c * d[:, 0] + s * d[:, 1]
        out[:-1, VY] = -s * d[:, 0] + c * d[:, 1]
        out[:-1, WZ] = np.angle(np.exp(1j * np.diff(yaw))) * fps
        out[-1, VX:WZ + 1] = out[-2, VX:WZ + 1]
    return out


def decode_motion(features: np.ndarray, fps: float = CANONICAL_FPS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint positions (T, 29), root positions (T, 3) and w,x,y,z quaternions (T, 4) of (T, 35) features.

    The root starts at the origin facing +x: yaw and planar position are the integrals
    of the yaw rate and of the heading-frame velocity (explicit Euler, the exact
    inverse of :func:`encode_motion`).
    """
    f = np.asarray(features, dtype=np.float64)
    T = f.shape[0]
    yaw = np.concatenate([[0.0], np.cumsum(f[:-1, WZ]) / fps])
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    step = np.stack([c * f[:-1, VX] - s * f[:-1, VY], s * f[:-1, VX] + c * f[:-1, VY]], axis=-1) / fps
    pos = np.zeros((T, 3))
    pos[1:, :2] = np.cumsum(step, axis=0)
    pos[:, 2] = f[:, H]
    quat = _quat_zyx(yaw, f[:, PITCH], f[:, ROLL])
    return f[:, :NUM_JOINTS].copy(), pos, quat


def _mirror_tables() -> tuple[np.ndarray, np.ndarray]:
    """Feature permutation and signs of the left-right mirror image (for training augmentation)."""
    names = list(FEATURE_NAMES)
    perm = np.arange(NUM_FEATURES)
    sign = np.ones(NUM_FEATURES)
    for i, n in enumerate(names):
        other = n.replace("left_", "@").replace("right_", "left_").replace("@", "right_")
        perm[i] = names.index(other)
        if any(k in n for k in ("_roll_", "_yaw_")):
            sign[i] = -1.0
    sign[[VY, WZ, ROLL]] = -1.0
    return perm, sign


MIRROR_PERM, MIRROR_SIGN = _mirror_tables()


def mirror_features(features: np.ndarray) -> np.ndarray:
    """The mirror image (x-z plane) of ``features`` (..., 35): left and right swapped, lateral signs flipped."""
    return np.asarray(features)[..., MIRROR_PERM] * MIRROR_SIGN


def trajectory_features(traj: Trajectory) -> np.ndarray:
    """(T, 35) model features of a canonical trajectory (what training windows are cut from)."""
    return encode_motion(traj.joint_pos, traj.root_pos, traj.root_quat_wxyz(), traj.fps)
