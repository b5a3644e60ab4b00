"""An asset's motion at the rate a format is written at, in the model's joint order, with body states.

Shared by every built-in exporter (:class:`SampledExporter`: check the path, sample, write); knows no format. At the asset's own rate the stored arrays are
used as they are. At another rate joints and root position are interpolated linearly and
the root orientation by slerp (the converters' resampler, :mod:`skillmotion_io.converters.resample`),
and velocities are re-derived by central differences at the new rate, as SPEC.md section 4.3
defines them. Body states come from the project's forward kinematics
(:meth:`skillmotion_io.kinematics.RobotKinematics.body_states`) on the embodiment's MuJoCo
model, the mjlab G1 for the G1 profiles, so bodies are in that model's depth-first order.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.converters.resample import resample_linear, resample_quat, target_times
from skillmotion_io.exporters.base import ExportedFile, MotionExporter, unsupported
from skillmotion_io.kinematics import BodyStates, RobotKinematics, kinematics_for
from skillmotion_io.model.asset import SkillAsset

RATE_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class SampledMotion:
    """Positions and world-frame velocities at ``fps``, joints in ``joint_names`` order (w,x,y,z)."""

    fps: float
    joint_names: tuple[str, ...]
    joint_pos: np.ndarray  # (T, J)
    joint_vel: np.ndarray  # (T, J)
    root_pos: np.ndarray  # (T, 3)
    root_quat_wxyz: np.ndarray  # (T, 4)
    root_lin_vel: np.ndarray  # (T, 3) world frame
    root_ang_vel: np.ndarray  # (T, 3) world frame
    kinematics: RobotKinematics

    @property
    def num_frames(self) -> int:
        return int(self.joint_pos.shape[0])

    def body_states(self, *, velocities: bool = True) -> BodyStates:
        """Every body's world pose (and origin velocity) per frame, from forward kinematics."""
        k = self.kinematics
        qpos = k.qpos(self.joint_names, self.joint_pos, self.root_pos, self.root_quat_wxyz)
        qvel = k.qvel(self.joint_names, self.joint_vel, self.root_quat_wxyz, self.root_lin_vel,
                      self.root_ang_vel) if velocities else None
        return k.body_states(qpos, qvel)


def _model_order(asset: SkillAsset, kinematics: RobotKinematics, format_id: str) -> np.ndarray:
    """Column indices that put the asset's joints in the model's qpos order."""
    names = asset.trajectory.joint_names
    order = kinematics.joint_order
    missing = [n for n in order if n not in names]
    extra = [n for n in names if n not in order]
    if missing or extra:
        raise unsupported(asset, format_id, f"its joints do not match the {kinematics.profile.name} model "
                          f"(missing {', '.join(missing[:3]) or 'none'}; unknown {', '.join(extra[:3]) or 'none'})")
    index = {n: i for i, n in enumerate(names)}
    return np.array([index[n] for n in order])


def sample(asset: SkillAsset, fps: float, format_id: str, *, profile: str = "unitree_g1_29dof") -> SampledMotion:
    """``asset`` at ``fps`` Hz in the joint order of ``profile``'s model (the exporters' G1)."""
    embodiment = asset.execution.embodiment
    if embodiment != profile:
        raise unsupported(asset, format_id, f"it is written for {profile}; the asset's embodiment is {embodiment}")
    kinematics = kinematics_for(profile)
    cols = _model_order(asset, kinematics, format_id)
    traj = asset.trajectory
    q = np.asarray(traj.joint_pos, dtype=np.float64)[:, cols]
    pos = np.asarray(traj.root_pos, dtype=np.float64)
    quat = traj.root_quat_wxyz()
    names = kinematics.joint_order
    if abs(fps - traj.fps) <= RATE_TOLERANCE * max(1.0, fps):
        return SampledMotion(fps=float(traj.fps), joint_names=names, joint_pos=q,
                             joint_vel=np.asarray(traj.joint_vel, dtype=np.float64)[:, cols], root_pos=pos,
                             root_quat_wxyz=quat, root_lin_vel=traj.root_lin_vel_world(),
                             root_ang_vel=traj.root_ang_vel_world(), kinematics=kinematics)
    times = target_times(traj.num_frames, traj.fps, fps)
    if times.shape[0] < 2:
        raise unsupported(asset, format_id, f"{traj.duration_s:.3f} s is less than two frames at {fps:g} Hz")
    q = resample_linear(q, traj.fps, times)
    pos = resample_linear(pos, traj.fps, times)
    quat = rotations.quat_normalize(resample_quat(quat, traj.fps, times))
    dt = 1.0 / fps
    return SampledMotion(fps=float(fps), joint_names=names, joint_pos=q, joint_vel=np.gradient(q, dt, axis=0),
                         root_pos=pos, root_quat_wxyz=quat, root_lin_vel=np.gradient(pos, dt, axis=0),
                         root_ang_vel=rotations.angular_velocity_world(quat, dt), kinematics=kinematics)


def rate_array(fps: float) -> np.ndarray:
    """``fps`` as the (1,) array the NPZ formats store: int64 for a whole rate (as mjlab and holosoma
    write it), float64 otherwise."""
    return np.array([int(round(fps))], dtype=np.int64) if abs(fps - round(fps)) < 1e-9 else \
        np.array([fps], dtype=np.float64)


class SampledExporter(MotionExporter):
    """A format written from the asset sampled at the export rate: :meth:`write` checks the file's suffix,
    samples the asset (:func:`sample`) and hands the motion to :meth:`write_motion`."""

    def write(self, asset: SkillAsset, path: Path, *, fps: float) -> ExportedFile:
        self.check_path(path)
        motion = sample(asset, fps, self.format_id)
        extra = self.write_motion(asset, motion, path)
        return ExportedFile(asset.id, path, self.format_id, motion.fps, motion.num_frames, extra_files=extra)

    @abc.abstractmethod
    def write_motion(self, asset: SkillAsset, m: SampledMotion, path: Path) -> tuple[Path, ...]:
        """Write ``m`` (``asset`` at the export rate) to ``path`` atomically; return the files written beside it."""
