"""The MuJoCo backend: the profile's model compiled by MuJoCo (meshes stripped), read with ``mj_kinematics``.

MuJoCo is the ``sim`` extra, so it is imported inside the functions that need it; importing this module
does not import it. The runner uses :class:`CollisionGeometry` and :func:`strip_visuals` on its own scenes.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from skillmotion_io.assets import robot_model_path
from skillmotion_io.kinematics.base import BodyStates, RobotKinematics

if TYPE_CHECKING:
    import mujoco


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
