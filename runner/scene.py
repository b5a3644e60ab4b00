"""The simulated scene: the G1 model with a floor and PD actuators, built with MjSpec.

The model (mjlab 1.6.0's g1.xml) has no floor and no actuators. Each joint gets a
MuJoCo actuator that computes the tracker's PD law inside every physics step,
tau = kp (target - q) - kd qdot, clipped to the tracker's effort limit, so a control
step is one ``mj_step(..., nstep=decimation)`` call in C.

The model's own physics settings are kept (every collision geom collides with every other,
Newton solver, tolerance 1e-8). Nearly all of a step's time is the constraint solver on the
foot contacts (about 40 rows, 1-2 Newton iterations); ``bench/studies/physics_cost.py`` measured the
alternatives with TWIST2 on the tracker benchmark's 30 trajectories and the 10 walks: floor-only
collisions change 19 of the 40 records (same successes, mean joint error 0.0857 -> 0.0852 and
0.0708 -> 0.0711 rad), tolerance 1e-6 and the CG solver change all 40, and none of them, nor
fewer line-search iterations or islands off (records unchanged), saves time beyond the noise
of the shared machine.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from skillmotion_io.assets import robot_model_path
from skillmotion_io.kinematics import strip_visuals
from skillmotion_runner.g1_constants import ARMATURE, JOINT_NAMES, PROFILE

FLOOR_NAME = "floor"
TORSO_BODY = "torso_link"


@dataclass(frozen=True)
class SceneConfig:
    """Physics settings of one tracker; hashable so compiled models can be cached per config."""

    physics_dt: float
    kp: tuple[float, ...]
    kd: tuple[float, ...]
    effort_limit: tuple[float, ...]
    armature: tuple[float, ...] = tuple(ARMATURE)
    integrator: str = "implicitfast"
    visuals: bool = False  # mesh geoms are not needed for physics; Rerun loads its own copy


@dataclass
class Scene:
    model: mujoco.MjModel
    joint_qpos: np.ndarray  # (J,) qpos addresses of JOINT_NAMES
    joint_dof: np.ndarray  # (J,) dof addresses
    floor_geom: int
    body_names: tuple[str, ...]
    torso_body: int

    def new_data(self) -> mujoco.MjData:
        return mujoco.MjData(self.model)


def _build(cfg: SceneConfig) -> Scene:
    spec = mujoco.MjSpec.from_file(str(robot_model_path(PROFILE)))
    if not cfg.visuals:
        strip_visuals(spec)
    spec.option.timestep = cfg.physics_dt
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{cfg.integrator.upper()}")
    floor = spec.worldbody.add_geom()
    floor.name = FLOOR_NAME
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [0, 0, 0.05]
    floor.condim = 3
    floor.friction = [1.0, 0.005, 0.0001]
    for i, name in enumerate(JOINT_NAMES):
        joint = spec.joint(name)
        joint.armature = cfg.armature[i]
        act = spec.add_actuator()
        act.name = name
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.gainprm[0] = cfg.kp[i]
        act.biasprm[0:3] = [0.0, -cfg.kp[i], -cfg.kd[i]]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-cfg.effort_limit[i], cfg.effort_limit[i]]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    model = spec.compile()
    jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
    return Scene(model=model, joint_qpos=model.jnt_qposadr[jids].copy(), joint_dof=model.jnt_dofadr[jids].copy(),
                 floor_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_NAME),
                 body_names=tuple(model.body(b).name for b in range(1, model.nbody)),
                 torso_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY))


@lru_cache(maxsize=8)
def build_scene(cfg: SceneConfig) -> Scene:
    """The compiled scene for ``cfg`` (cached per process; MjData are made per episode)."""
    return _build(cfg)
