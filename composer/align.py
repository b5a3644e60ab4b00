"""Alignment: a successor is moved in planar position and heading to continue its predecessor.

Heights and joints are never changed here. The successor's entry frame is placed
where the predecessor's root would be after ``lead_s`` seconds at the mean of the
two velocities, so a seam of that length neither stalls nor jumps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillmotion_io import rotations


@dataclass(frozen=True, eq=False)
class RootPath:
    """A root trajectory in the world frame: positions, w,x,y,z orientations and planar velocities."""

    pos: np.ndarray  # (N, 3)
    quat: np.ndarray  # (N, 4)
    vel: np.ndarray  # (N, 3) world linear velocity
    yaw_rate: np.ndarray  # (N,)


def planar_transform(pos: np.ndarray, quat: np.ndarray, vel: np.ndarray, *, pivot: np.ndarray, dyaw: float,
                     target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotate by ``dyaw`` about ``pivot`` (planar) and move ``pivot`` to ``target``; z untouched."""
    c, s = np.cos(dyaw), np.sin(dyaw)
    rot = np.array([[c, -s], [s, c]])
    out = pos.copy()
    out[:, :2] = (pos[:, :2] - pivot[:2]) @ rot.T + target[:2]
    v = vel.copy()
    v[:, :2] = vel[:, :2] @ rot.T
    q = rotations.quat_mul(np.broadcast_to(rotations.yaw_quat(dyaw), quat.shape), quat)
    return out, q, v


def alignment_for(prev_pos: np.ndarray, prev_quat: np.ndarray, prev_vel: np.ndarray, prev_yaw_rate: float,
                  next_pos: np.ndarray, next_quat: np.ndarray, next_vel_local: np.ndarray, next_yaw_rate: float,
                  lead_s: float) -> tuple[float, np.ndarray]:
    """(dyaw, target position) that continue the predecessor's exit into the successor's entry.

    ``next_vel_local`` is the successor's entry velocity in its own heading frame: after
    alignment it points along the predecessor's heading plus the seam's turn.
    """
    yaw_a = float(rotations.yaw(prev_quat))
    yaw_b = float(rotations.yaw(next_quat))
    yaw_target = yaw_a + lead_s * 0.5 * (prev_yaw_rate + next_yaw_rate)
    heading = rotations.yaw_quat(yaw_target)
    v_next_world = rotations.quat_rotate(heading, next_vel_local)
    target = prev_pos.copy()
    target[:2] = prev_pos[:2] + lead_s * 0.5 * (prev_vel[:2] + v_next_world[:2])
    return yaw_target - yaw_b, target
