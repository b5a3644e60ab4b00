"""Assemble complete assets from joint-space motion: velocities, attributes, boundaries.

Converters and source adapters produce positions; everything derivable is derived
here, once, the way the spec defines it (central differences).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.model import (
    Admission,
    ExecutionDescriptor,
    InterfaceRequirements,
    MotionAttributes,
    Provenance,
    SemanticDescriptor,
    SkillAsset,
    Trajectory,
    compute_boundaries,
)

LOCOMOTION_SPEED = 0.15  # m/s of mean planar root speed above which a skill is locomotion


def make_trajectory(*, fps: float, joint_names: tuple[str, ...], joint_pos: np.ndarray, root_pos: np.ndarray,
                    root_quat_wxyz: np.ndarray, contacts: np.ndarray | None = None,
                    contact_confidence: np.ndarray | None = None, body_names: tuple[str, ...] | None = None,
                    body_pos: np.ndarray | None = None, body_quat_wxyz: np.ndarray | None = None,
                    dtype: str = "float64") -> Trajectory:
    """A canonical trajectory (w,x,y,z, world-frame velocities) with derived velocities.

    Unknown contacts are stored as 0 with confidence 0, never as "no contact".
    """
    dt = 1.0 / fps
    q = np.asarray(joint_pos, dtype=np.float64)
    quat = rotations.quat_normalize(np.asarray(root_quat_wxyz, dtype=np.float64))
    # keep the quaternion sign continuous so differences and slerp take the short way
    flips = np.cumprod(np.where(np.sum(quat[1:] * quat[:-1], axis=-1) < 0, -1.0, 1.0))
    quat[1:] *= flips[:, None]
    T = q.shape[0]
    if contacts is None:
        contacts = np.zeros((T, 2))
        contact_confidence = np.zeros((T, 2))
    elif contact_confidence is None:
        contact_confidence = np.ones((T, 2))
    cast = np.dtype(dtype)
    return Trajectory(
        fps=float(fps), joint_names=tuple(joint_names),
        joint_pos=q.astype(cast), joint_vel=np.gradient(q, dt, axis=0).astype(cast),
        root_pos=np.asarray(root_pos, dtype=np.float64).astype(cast), root_quat=quat.astype(cast),
        root_lin_vel=np.gradient(np.asarray(root_pos, dtype=np.float64), dt, axis=0).astype(cast),
        root_ang_vel=rotations.angular_velocity_world(quat, dt).astype(cast),
        contacts=np.asarray(contacts, dtype=np.float64).astype(cast),
        contact_confidence=np.asarray(contact_confidence, dtype=np.float64).astype(cast),
        body_names=body_names,
        body_pos=None if body_pos is None else np.asarray(body_pos).astype(cast),
        body_quat=None if body_quat_wxyz is None else np.asarray(body_quat_wxyz).astype(cast),
    )


def rebuild_trajectory(traj: Trajectory, **changes: Any) -> Trajectory:
    """``traj`` with some inputs of :func:`make_trajectory` replaced and every derived array re-derived."""
    inputs: dict[str, Any] = dict(
        fps=traj.fps, joint_names=traj.joint_names, joint_pos=traj.joint_pos, root_pos=traj.root_pos,
        root_quat_wxyz=traj.root_quat_wxyz(), contacts=traj.contacts, contact_confidence=traj.contact_confidence,
        body_names=traj.body_names, body_pos=traj.body_pos,
        body_quat_wxyz=None if traj.body_quat is None else rotations.to_wxyz(np.asarray(traj.body_quat),
                                                                            traj.quaternion_order),
        dtype=traj.dtype)
    inputs.update(changes)
    return make_trajectory(**inputs)


def describe_motion(traj: Trajectory) -> MotionAttributes:
    """Locomotion or stationary, the dominant direction and speed, from the root path."""
    pos = np.asarray(traj.root_pos, dtype=np.float64)
    duration = traj.duration_s
    planar = pos[-1, :2] - pos[0, :2]
    path_speed = float(np.mean(np.linalg.norm(traj.root_lin_vel_world()[:, :2], axis=-1)))
    heading0 = float(rotations.yaw(traj.root_quat_wxyz()[0]))
    turn = float(np.unwrap(rotations.yaw(traj.root_quat_wxyz()))[-1] - heading0)
    if path_speed < LOCOMOTION_SPEED:
        direction = "turn_left" if turn > 1.0 else "turn_right" if turn < -1.0 else "none"
        return MotionAttributes(motion_type="stationary", duration_s=duration, direction=direction,
                                speed_mps=path_speed)
    c, s = np.cos(-heading0), np.sin(-heading0)
    local = np.array([c * planar[0] - s * planar[1], s * planar[0] + c * planar[1]])
    if np.linalg.norm(local) < 0.3 * path_speed * duration:
        direction = "mixed"
    elif abs(local[0]) >= abs(local[1]):
        direction = "forward" if local[0] > 0 else "backward"
    else:
        direction = "left" if local[1] > 0 else "right"
    return MotionAttributes(motion_type="locomotion", duration_s=duration, direction=direction,
                            speed_mps=path_speed)


def make_asset(*, asset_id: str, trajectory: Trajectory, label: str, provenance: Provenance,
               aliases: tuple[str, ...] = (), embodiment: str = "unitree_g1_29dof",
               locked_joints: tuple[str, ...] = (), tags: tuple[str, ...] = (),
               admission: Admission | None = None) -> SkillAsset:
    get_profile(embodiment)  # fail early on an unknown profile
    attrs = describe_motion(trajectory)
    if tags:
        attrs = MotionAttributes(motion_type=attrs.motion_type, duration_s=attrs.duration_s,
                                 direction=attrs.direction, speed_mps=attrs.speed_mps, tags=tags)
    return SkillAsset(
        id=asset_id,
        trajectory=trajectory,
        semantic=SemanticDescriptor(label=label, aliases=aliases, attributes=attrs, provenance=provenance),
        boundary=compute_boundaries(trajectory),
        execution=ExecutionDescriptor(
            embodiment=embodiment, locked_joints=locked_joints,
            interface=InterfaceRequirements(reference_rate_hz=trajectory.fps),
            admission=admission or Admission(),
        ),
    )
