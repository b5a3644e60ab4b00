"""Which backend a caller gets: MuJoCo's where it is installed (the ``sim`` extra), else the NumPy one.

One model per profile and process is built and cached, so checks over many trajectories pay the
compile once.
"""

from __future__ import annotations

from functools import lru_cache

from skillmotion_io.kinematics.base import RobotKinematics
from skillmotion_io.kinematics.mjcf import MjcfKinematics
from skillmotion_io.kinematics.mujoco import MujocoKinematics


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
    return MjcfKinematics(profile)


@lru_cache(maxsize=4)
def mujoco_kinematics_for(profile: str) -> MujocoKinematics:
    """The MuJoCo model itself, for callers that run MuJoCo on it (the runner)."""
    return MujocoKinematics(profile)
