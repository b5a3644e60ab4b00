"""The animated preview of one asset: a stick figure of body positions from forward kinematics.

The page draws it on a canvas, so each preview is a small file of points, not pictures: the
world positions of a few bodies (and three points fixed to bodies: the head and the toes) at
about 15 frames a second, in millimetres as little-endian int16 relative to the first frame's
pelvis on the floor, base64-encoded inside a script (``file://`` pages may load scripts, not
fetch files). The page interpolates between frames.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass

import numpy as np

from skillmotion_io.kinematics import RobotKinematics
from skillmotion_io.model import SkillAsset
from skillmotion_io.rotations import quat_rotate

PREVIEW_FPS = 15.0
MAX_PREVIEW_FRAMES = 600  # a longer clip is sampled more sparsely (40 s at 15 fps)

# (point, body, offset in the body's frame): the G1's skeleton as the page draws it
POINTS: tuple[tuple[str, str, tuple[float, float, float]], ...] = (
    ("pelvis", "pelvis", (0.0, 0.0, 0.0)),
    ("l_hip", "left_hip_roll_link", (0.0, 0.0, 0.0)),
    ("l_knee", "left_knee_link", (0.0, 0.0, 0.0)),
    ("l_ankle", "left_ankle_roll_link", (0.0, 0.0, 0.0)),
    ("l_toe", "left_ankle_roll_link", (0.14, 0.0, -0.03)),
    ("r_hip", "right_hip_roll_link", (0.0, 0.0, 0.0)),
    ("r_knee", "right_knee_link", (0.0, 0.0, 0.0)),
    ("r_ankle", "right_ankle_roll_link", (0.0, 0.0, 0.0)),
    ("r_toe", "right_ankle_roll_link", (0.14, 0.0, -0.03)),
    ("torso", "torso_link", (0.0, 0.0, 0.0)),
    ("neck", "torso_link", (0.0, 0.0, 0.33)),
    ("head", "torso_link", (0.0, 0.0, 0.45)),
    ("l_shoulder", "left_shoulder_roll_link", (0.0, 0.0, 0.0)),
    ("l_elbow", "left_elbow_link", (0.0, 0.0, 0.0)),
    ("l_hand", "left_wrist_yaw_link", (0.0, 0.0, 0.0)),
    ("r_shoulder", "right_shoulder_roll_link", (0.0, 0.0, 0.0)),
    ("r_elbow", "right_elbow_link", (0.0, 0.0, 0.0)),
    ("r_hand", "right_wrist_yaw_link", (0.0, 0.0, 0.0)),
)
BONES: tuple[tuple[str, str], ...] = (
    ("pelvis", "l_hip"), ("l_hip", "l_knee"), ("l_knee", "l_ankle"), ("l_ankle", "l_toe"),
    ("pelvis", "r_hip"), ("r_hip", "r_knee"), ("r_knee", "r_ankle"), ("r_ankle", "r_toe"),
    ("pelvis", "torso"), ("torso", "neck"), ("neck", "head"),
    ("neck", "l_shoulder"), ("l_shoulder", "l_elbow"), ("l_elbow", "l_hand"),
    ("neck", "r_shoulder"), ("r_shoulder", "r_elbow"), ("r_elbow", "r_hand"),
)


@dataclass(frozen=True)
class Skeleton:
    """The points of :data:`POINTS` the model has, and the bones between them (indices into ``names``)."""

    names: tuple[str, ...]
    bodies: tuple[int, ...]  # index into the kinematics' body_names
    offsets: np.ndarray  # (P, 3)
    bones: tuple[tuple[int, int], ...]

    def to_dict(self) -> dict:
        return {"points": list(self.names), "bones": [list(b) for b in self.bones], "fps": PREVIEW_FPS}


def skeleton_for(kinematics: RobotKinematics) -> Skeleton:
    index = {name: i for i, name in enumerate(kinematics.body_names)}
    kept = [(p, index[b], off) for p, b, off in POINTS if b in index]
    names = tuple(p for p, _, _ in kept)
    where = {p: i for i, p in enumerate(names)}
    bones = tuple((where[a], where[b]) for a, b in BONES if a in where and b in where)
    return Skeleton(names, tuple(b for _, b, _ in kept), np.array([o for _, _, o in kept], dtype=np.float64), bones)


def sample_frames(num_frames: int, fps: float) -> np.ndarray:
    """The frames the preview keeps: every k-th (about ``PREVIEW_FPS``), the last one included."""
    step = max(1, round(fps / PREVIEW_FPS), -(-num_frames // MAX_PREVIEW_FRAMES))
    frames = np.arange(0, num_frames, step)
    return frames if frames[-1] == num_frames - 1 else np.append(frames, num_frames - 1)


def preview_points(asset: SkillAsset, kinematics: RobotKinematics, skeleton: Skeleton) -> tuple[np.ndarray, float]:
    """(F, P, 3) point positions in metres at the sampled frames, and their rate."""
    traj = asset.trajectory
    frames = sample_frames(traj.num_frames, traj.fps)
    qpos = kinematics.qpos(traj.joint_names, np.asarray(traj.joint_pos)[frames], np.asarray(traj.root_pos)[frames],
                           traj.root_quat_wxyz()[frames])
    states = kinematics.body_states(qpos)
    body = list(skeleton.bodies)
    pos, quat = states.pos[:, body], states.quat_wxyz[:, body]
    points = pos + quat_rotate(quat, np.broadcast_to(skeleton.offsets, pos.shape))
    rate = traj.fps / (frames[1] - frames[0]) if len(frames) > 1 else traj.fps
    return points, float(rate)


def encode_points(points: np.ndarray) -> str:
    """Millimetres as little-endian int16 relative to the first frame's pelvis on the floor, in base64."""
    origin = np.array([points[0, 0, 0], points[0, 0, 1], 0.0])
    mm = np.clip(np.round((points - origin) * 1000.0), -32768, 32767).astype("<i2")
    return base64.b64encode(mm.tobytes()).decode("ascii")
