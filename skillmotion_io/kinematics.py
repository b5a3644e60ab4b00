"""Forward kinematics of an embodiment's MuJoCo model, for checks that need geometry.

Ground levelling, contact inference and the ground-penetration and foot-skating
checks all ask the same questions per frame: how low is each foot's collision
geometry, where is each foot, and how low is any other collision geometry. The
runner's fall check asks how low every collision geometry is (which parts a reference
puts on the floor). Exporters ask where every body is and how fast it moves
(:meth:`RobotKinematics.body_states`). This module answers them with
``mujoco.mj_kinematics`` on the profile's model (meshes stripped: collision geometry
is primitive) where MuJoCo is installed (the ``sim`` extra), and otherwise with the
NumPy reading of the same MJCF file in :mod:`skillmotion_io.mjcf_kinematics`, so the
core install converts, validates and exports without a simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from skillmotion_io.assets import robot_model_path
from skillmotion_io.model import Trajectory
from skillmotion_io.profiles import get_profile
from skillmotion_io.rotations import quat_rotate_inverse

if TYPE_CHECKING:
    import mujoco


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


def strip_visuals(spec: mujoco.MjSpec) -> None:
    """Remove mesh geoms and meshes: kinematics and collision need neither (and compile 10x faster)."""
    import mujoco

    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)


class CollisionGeometry:
    """The colliding geoms of a compiled model and how low each reaches (capsule and sphere bounds)."""

    def __init__(self, model: mujoco.MjModel, foot_bodies: tuple[str, ...] = (), exclude: tuple[int, ...] = ()) -> None:
        import mujoco

        m = model
        colliding = [g for g in range(m.ngeom) if (m.geom_contype[g] or m.geom_conaffinity[g]) and g not in exclude
                     and m.geom_bodyid[g] != 0]
        self.geom_ids = np.array(colliding)
        self.geom_names = tuple(m.geom(g).name or f"geom{g}" for g in colliding)
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in foot_bodies]
        self.foot_body_ids = np.array(ids, dtype=np.int64)
        body_of = m.geom_bodyid[self.geom_ids]
        self.foot_side = np.full(len(colliding), -1)
        for side, b in enumerate(ids):
            self.foot_side[body_of == b] = side
        types = m.geom_type[self.geom_ids]
        self.radius = m.geom_size[self.geom_ids, 0].copy()
        self.half_length = np.where(types == mujoco.mjtGeom.mjGEOM_CAPSULE, m.geom_size[self.geom_ids, 1], 0.0)
        # geometry neither sphere nor capsule: bounded by its bounding sphere (conservative)
        other = (types != mujoco.mjtGeom.mjGEOM_CAPSULE) & (types != mujoco.mjtGeom.mjGEOM_SPHERE)
        self.radius[other] = m.geom_rbound[self.geom_ids[other]]

    def lowest_z(self, data: mujoco.MjData) -> np.ndarray:
        """Lowest point of each colliding geom after ``mj_kinematics`` (world z)."""
        axis_z = data.geom_xmat[self.geom_ids, 8]  # z component of each geom's local z axis
        return data.geom_xpos[self.geom_ids, 2] - np.abs(axis_z) * self.half_length - self.radius


class GeometryTable(Protocol):
    """The colliding geoms a backend reports on: their names and which foot (0, 1; -1 none) each is on."""

    @property
    def geom_names(self) -> tuple[str, ...]: ...

    @property
    def foot_side(self) -> np.ndarray: ...


class RobotKinematics:
    """Forward kinematics for one embodiment profile; build once (:func:`kinematics_for`), reuse for many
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


class MujocoKinematics(RobotKinematics):
    """The profile's model compiled by MuJoCo (meshes stripped), evaluated with ``mj_kinematics``."""

    def __init__(self, profile: str = "unitree_g1_29dof", model_path: Path | None = None) -> None:
        import mujoco

        super().__init__(profile)
        path = model_path or robot_model_path(profile)
        spec = mujoco.MjSpec.from_file(str(path))
        strip_visuals(spec)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.nq, self.nv = int(m.nq), int(m.nv)
        hinges = [j for j in range(m.njnt) if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE]
        self.joint_qpos = {m.joint(j).name: int(m.jnt_qposadr[j]) for j in hinges}
        self.joint_dof = {m.joint(j).name: int(m.jnt_dofadr[j]) for j in hinges}
        free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        self.root_qpos = int(m.jnt_qposadr[free[0]]) if free else None
        self.root_dof = int(m.jnt_dofadr[free[0]]) if free else None
        self.geometry: CollisionGeometry = CollisionGeometry(m, self.profile.contact_bodies)

    def sweep(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        import mujoco

        m, d, g = self.model, self.data, self.geometry
        n = qpos.shape[0]
        low = np.empty((n, len(g.geom_ids)))
        foot_pos = np.empty((n, 2, 3))
        for t in range(n):
            d.qpos[:] = qpos[t]
            mujoco.mj_kinematics(m, d)
            low[t] = g.lowest_z(d)
            foot_pos[t] = d.xpos[g.foot_body_ids]
        return low, foot_pos

    @property
    def body_names(self) -> tuple[str, ...]:
        return tuple(self.model.body(b).name for b in range(1, self.model.nbody))

    def body_states(self, qpos: np.ndarray, qvel: np.ndarray | None = None) -> BodyStates:
        """As :meth:`RobotKinematics.body_states`: ``mj_comVel``'s spatial velocities moved from the
        subtree centre of mass to the body origin."""
        import mujoco

        m, d = self.model, self.data
        n, nb = qpos.shape[0], m.nbody - 1
        pos, quat = np.empty((n, nb, 3)), np.empty((n, nb, 4))
        lin = np.empty((n, nb, 3)) if qvel is not None else None
        ang = np.empty((n, nb, 3)) if qvel is not None else None
        root_of = m.body_rootid[1:]
        for t in range(n):
            d.qpos[:] = qpos[t]
            mujoco.mj_kinematics(m, d)
            pos[t] = d.xpos[1:]
            quat[t] = d.xquat[1:]
            if qvel is not None:
                assert lin is not None and ang is not None
                d.qvel[:] = qvel[t]
                mujoco.mj_comPos(m, d)
                mujoco.mj_comVel(m, d)
                w = d.cvel[1:, :3]
                ang[t] = w
                lin[t] = d.cvel[1:, 3:] + np.cross(w, d.xpos[1:] - d.subtree_com[root_of])
        return BodyStates(self.body_names, pos, quat, lin, ang)


@dataclass(frozen=True, eq=False)
class BodyStates:
    """Per-frame world states of a model's bodies (quaternions w,x,y,z)."""

    names: tuple[str, ...]
    pos: np.ndarray  # (T, B, 3)
    quat_wxyz: np.ndarray  # (T, B, 4)
    lin_vel: np.ndarray | None = None  # (T, B, 3) of each body frame's origin, world frame
    ang_vel: np.ndarray | None = None  # (T, B, 3) world frame


def have_mujoco() -> bool:
    """Whether MuJoCo is importable (the ``sim`` extra is installed)."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


@lru_cache(maxsize=4)
def kinematics_for(profile: str) -> RobotKinematics:
    """One cached model per profile and process: MuJoCo's where installed (compiling takes ~60 ms
    without meshes), else the NumPy reading of the same MJCF file."""
    if have_mujoco():
        return mujoco_kinematics_for(profile)
    from skillmotion_io.mjcf_kinematics import MjcfKinematics

    return MjcfKinematics(profile)


@lru_cache(maxsize=4)
def mujoco_kinematics_for(profile: str) -> MujocoKinematics:
    """The MuJoCo model itself, for callers that run MuJoCo on it (the runner)."""
    return MujocoKinematics(profile)
