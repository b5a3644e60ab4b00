"""The motion state a composer compares at splice frames, as pure functions of a trajectory.

A composer ranks candidate splices by the state at an exit and an entry frame (joint
positions, velocities and accelerations, root height, root velocity in the heading frame,
foot contacts), by whether the robot is supported there, and by how fast the clip moves
overall. The library stores these at each asset's entry candidates when the asset is added
(:mod:`skillmotion_io.library.boundary_profiles`), so that a composer can screen thousands of assets
without reading their frames; a composer that loads a clip computes them with the same
functions, so both give the same numbers, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.model import Trajectory


@dataclass(frozen=True, eq=False)
class MotionFeatures:
    """A trajectory's arrays as float64 with the derivatives composition uses (all (n, ...))."""

    fps: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    pos: np.ndarray
    quat: np.ndarray  # w, x, y, z
    vel: np.ndarray  # root linear velocity, world frame
    acc: np.ndarray
    yaw: np.ndarray  # unwrapped heading
    yaw_rate: np.ndarray
    contacts: np.ndarray
    confidence: np.ndarray

    @classmethod
    def of(cls, traj: Trajectory) -> MotionFeatures:
        fps, n = traj.fps, traj.num_frames
        qd = np.asarray(traj.joint_vel, dtype=np.float64)
        vel = traj.root_lin_vel_world()
        quat = traj.root_quat_wxyz()
        yaw = np.unwrap(rotations.yaw(quat))
        return cls(fps=fps, q=np.asarray(traj.joint_pos, dtype=np.float64), qd=qd,
                   qdd=np.gradient(qd, 1.0 / fps, axis=0) if n > 1 else np.zeros_like(qd),
                   pos=np.asarray(traj.root_pos, dtype=np.float64), quat=quat, vel=vel,
                   acc=np.gradient(vel, 1.0 / fps, axis=0) if n > 1 else np.zeros_like(vel), yaw=yaw,
                   yaw_rate=np.gradient(yaw, 1.0 / fps) if n > 1 else np.zeros(n),
                   contacts=np.asarray(traj.contacts, dtype=np.float64),
                   confidence=np.asarray(traj.contact_confidence, dtype=np.float64))

    def heading_velocity(self, frame: int) -> np.ndarray:
        """(3,) root velocity at ``frame`` in that frame's heading frame (alignment-invariant)."""
        return rotations.quat_rotate_inverse(rotations.yaw_quat(self.yaw[frame]), self.vel[frame])

    def support_speeds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per frame: the root's vertical velocity, the root's speed and the mean joint speed."""
        return self.vel[:, 2], np.linalg.norm(self.vel, axis=1), np.abs(self.qd).mean(axis=1)

    def speed_p95(self) -> np.ndarray:
        """(2,) 95th percentiles of the mean joint speed (rad/s) and of the root's vertical speed (m/s):
        what a kinematic prior of tracking difficulty reads."""
        return np.array([np.percentile(np.abs(self.qd).mean(axis=1), 95), np.percentile(np.abs(self.vel[:, 2]), 95)])


def supported(contacts: np.ndarray, confidence: np.ndarray, vertical: np.ndarray, root_speed: np.ndarray,
              joint_speed: np.ndarray, *, contact: float, max_vertical_speed: float, max_root_speed: float,
              max_joint_speed: float) -> np.ndarray:
    """Per frame, whether the robot is supported: a foot in contact where contacts are known (confidence
    > 0; unknown contacts are judged by the speeds alone) and moderate root and joint speeds."""
    known = confidence > 0
    foot = ((contacts >= contact) & known).any(axis=1) | ~known.any(axis=1)
    calm = (np.abs(vertical) <= max_vertical_speed) & (root_speed <= max_root_speed) & (joint_speed <= max_joint_speed)
    return foot & calm


@dataclass(frozen=True, eq=False)
class CandidateProfile:
    """The state at each entry candidate of one asset (rows in ``frames`` order) and its speed summary.

    Exactly what ranking an asset as a successor reads: the boundary mismatch's entry side, the
    seam's entry endpoint (joint acceleration included), whether each frame is supported, and the
    clip-wide speed percentiles of the tracking-difficulty prior.
    """

    frames: np.ndarray  # (k,) int: boundary.entry.candidates
    q: np.ndarray  # (k, J)
    qd: np.ndarray
    qdd: np.ndarray
    height: np.ndarray  # (k,)
    v_heading: np.ndarray  # (k, 3)
    contacts: np.ndarray  # (k, 2)
    confidence: np.ndarray  # (k, 2)
    vertical: np.ndarray  # (k,) root vertical velocity
    root_speed: np.ndarray  # (k,)
    joint_speed: np.ndarray  # (k,) mean over joints
    speed_p95: np.ndarray  # (2,)

    @classmethod
    def of(cls, features: MotionFeatures, frames: tuple[int, ...] | list[int]) -> CandidateProfile:
        idx = np.asarray(frames, dtype=np.int64)
        vertical, root_speed, joint_speed = features.support_speeds()
        v = np.stack([features.heading_velocity(int(f)) for f in idx]) if len(idx) else np.zeros((0, 3))
        return cls(frames=idx, q=features.q[idx], qd=features.qd[idx], qdd=features.qdd[idx],
                   height=features.pos[idx, 2], v_heading=v, contacts=features.contacts[idx],
                   confidence=features.confidence[idx], vertical=vertical[idx], root_speed=root_speed[idx],
                   joint_speed=joint_speed[idx], speed_p95=features.speed_p95())

    def row(self, frame: int) -> int | None:
        """The row of ``frame``, or None when it is not an entry candidate."""
        hits = np.flatnonzero(self.frames == frame)
        return int(hits[0]) if len(hits) else None


def candidate_profile(traj: Trajectory, frames: tuple[int, ...] | list[int]) -> CandidateProfile:
    """The candidate profile of a trajectory at ``frames`` (the asset's entry candidates)."""
    return CandidateProfile.of(MotionFeatures.of(traj), frames)
