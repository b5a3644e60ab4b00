"""What every forward-kinematics backend shares: the per-frame results and the profile's joint maps.

:class:`RobotKinematics` turns a trajectory into MuJoCo ``qpos``/``qvel`` and reduces a backend's
per-geom sweep to the questions the checks ask (:class:`CollisionFK`); a backend
(:mod:`skillmotion_io.kinematics.mujoco`, :mod:`skillmotion_io.kinematics.mjcf`) fills the joint maps
and the geometry and evaluates frames. Nothing here imports MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.model import Trajectory
from skillmotion_io.rotations import quat_rotate_inverse


@dataclass(frozen=True, eq=False)
class CollisionFK:
    """Per-frame geometry of one trajectory (z up, metres, the trajectory's world frame)."""

    foot_low_z: np.ndarray  # (T, 2) lowest point of each contact body's collision geometry, left then right
    foot_pos: np.ndarray  # (T, 2, 3) position of each contact body
    other_low_z: np.ndarray  # (T,) lowest point of any collision geometry not on a foot
    other_low_geom: np.ndarray  # (T,) index into ``geom_names`` of that geometry
    geom_names: tuple[str, ...]

    def shifted(self, dz: np.ndarray | float) -> CollisionFK:
        """The same geometry moved up by ``dz`` (a scalar or one value per frame)."""
        dz = np.broadcast_to(np.asarray(dz, dtype=np.float64), self.other_low_z.shape)
        pos = self.foot_pos.copy()
        pos[..., 2] += dz[:, None]
        return CollisionFK(self.foot_low_z + dz[:, None], pos, self.other_low_z + dz, self.other_low_geom,
                           self.geom_names)


@dataclass(frozen=True, eq=False)
class BodyStates:
    """Per-frame world states of a model's bodies (quaternions w,x,y,z)."""

    names: tuple[str, ...]
    pos: np.ndarray  # (T, B, 3)
    quat_wxyz: np.ndarray  # (T, B, 4)
    lin_vel: np.ndarray | None = None  # (T, B, 3) of each body frame's origin, world frame
    ang_vel: np.ndarray | None = None  # (T, B, 3) world frame



class GeometryTable(Protocol):
    """The colliding geoms a backend reports on: their names and which foot (0, 1; -1 none) each is on."""

    @property
    def geom_names(self) -> tuple[str, ...]: ...

    @property
    def foot_side(self) -> np.ndarray: ...


class RobotKinematics:
    """Forward kinematics for one embodiment profile; build once (:func:`skillmotion_io.kinematics.kinematics_for`), reuse for many
    trajectories. A backend fills the joint maps and :attr:`geometry`, and evaluates frames."""

    nq: int
    nv: int
    joint_qpos: dict[str, int]  # hinge and slide joints -> qpos address
    joint_dof: dict[str, int]  # ... -> qvel address
    root_qpos: int | None  # the free joint's qpos address
    root_dof: int | None
    geometry: GeometryTable

    def __init__(self, profile: str = "unitree_g1_29dof") -> None:
        self.profile = get_profile(profile)

    @property
    def body_names(self) -> tuple[str, ...]:
        """The model's bodies after the world, in MuJoCo's depth-first order (body 0 is the root)."""
        raise NotImplementedError

    def sweep(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T, G) lowest point of each colliding geom and (T, 2, 3) contact-body positions, per frame."""
        raise NotImplementedError

    def body_states(self, qpos: np.ndarray, qvel: np.ndarray | None = None) -> BodyStates:
        """World pose of every body (and with ``qvel`` the velocity of its frame origin) per frame.

        Bodies are those of :attr:`body_names`. Velocities are those of each body frame's origin
        (not of its centre of mass), world-aligned.
        """
        raise NotImplementedError

    def qpos(self, joint_names: tuple[str, ...], joint_pos: np.ndarray, root_pos: np.ndarray,
             root_quat_wxyz: np.ndarray) -> np.ndarray:
        """(T, nq) MuJoCo positions (joints mapped by name; joints the motion lacks stay at 0)."""
        q = np.zeros((joint_pos.shape[0], self.nq))
        if self.root_qpos is not None:
            q[:, self.root_qpos:self.root_qpos + 3] = root_pos
            q[:, self.root_qpos + 3:self.root_qpos + 7] = root_quat_wxyz
        joint_pos = np.asarray(joint_pos, dtype=np.float64)
        for j, name in enumerate(joint_names):
            adr = self.joint_qpos.get(name)
            if adr is not None:
                q[:, adr] = joint_pos[:, j]
        return q

    def collision_fk(self, traj: Trajectory) -> CollisionFK:
        return self.collision_fk_qpos(self.qpos(traj.joint_names, np.asarray(traj.joint_pos),
                                                np.asarray(traj.root_pos), traj.root_quat_wxyz()))

    def collision_fk_qpos(self, qpos: np.ndarray) -> CollisionFK:
        g = self.geometry
        low, foot_pos = self.sweep(qpos)
        n = qpos.shape[0]
        foot_low = np.stack([low[:, g.foot_side == s].min(axis=1) for s in (0, 1)], axis=1)
        rest = np.nonzero(g.foot_side < 0)[0]
        other_idx = rest[np.argmin(low[:, rest], axis=1)]
        return CollisionFK(foot_low, foot_pos, low[np.arange(n), other_idx], other_idx, g.geom_names)

    @property
    def joint_order(self) -> tuple[str, ...]:
        """The model's hinge and slide joints in qpos order (the order mjlab stores ``joint_pos`` in)."""
        return tuple(sorted(self.joint_qpos, key=self.joint_qpos.__getitem__))

    def qvel(self, joint_names: tuple[str, ...], joint_vel: np.ndarray, root_quat_wxyz: np.ndarray,
             root_lin_vel_world: np.ndarray, root_ang_vel_world: np.ndarray) -> np.ndarray:
        """(T, nv) MuJoCo velocities: the free joint's linear velocity in the world frame and its
        angular velocity in the root's own frame (MuJoCo's convention), joints mapped by name."""
        v = np.zeros((joint_vel.shape[0], self.nv))
        if self.root_dof is not None:
            adr = self.root_dof
            v[:, adr:adr + 3] = root_lin_vel_world
            v[:, adr + 3:adr + 6] = quat_rotate_inverse(np.asarray(root_quat_wxyz, dtype=np.float64),
                                                        np.asarray(root_ang_vel_world, dtype=np.float64))
        joint_vel = np.asarray(joint_vel, dtype=np.float64)
        for j, name in enumerate(joint_names):
            if name in self.joint_dof:
                v[:, self.joint_dof[name]] = joint_vel[:, j]
        return v
