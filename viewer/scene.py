"""The 3D scene: the G1's real meshes, posed for every frame by forward kinematics.

Why forward kinematics here: assets store joint angles and the root pose, and run logs (MCAP)
store the same minus body poses, so the pose of every body is recomputed with MuJoCo
(``mj_kinematics`` on the compiled model, which is exactly how the simulator placed them).
Meshes come from ``skillmotion_runner.logs.rerun_meshes`` (``load_robot``/``visual_mesh_geoms``, at the detail
``--meshes`` asks for), which already poses each mesh by the compiled model's geom pose in its body:
MuJoCo re-centres meshes when it compiles them, so the STL's own frame would put every part in the
wrong place. They are drawn as the episode logger draws them (``skillmotion_runner.logs.rerun_figure``): mesh
data logged once (static) per robot, a run's reference ghost an instance of it; only one
``Transform3D`` column per body (and a run's instance poses) change over time, sent with
``send_columns``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr

from skillmotion_runner.logs.rerun_figure import BodyPoses, log_figure, send_figure
from skillmotion_runner.logs.rerun_meshes import DEFAULT_MESHES, DEFAULT_PROFILE, RobotModel, load_robot
from skillmotion_runner.logs.rerun_style import FLOOR_RGBA, rgba8
from skillmotion_viewer.recorder import Recorder

FEET = ("left_ankle_roll_link", "right_ankle_roll_link")  # the G1's contact bodies (Trajectory default)
CONTACT_RGBA = (40, 200, 90, 255)  # a foot on the floor
AIR_RGBA = (150, 150, 150, 120)  # a foot in the air
FLOOR_MARGIN_M = 1.0


class RobotScene:
    """One robot model (cached across recordings) and a private ``MjData`` for kinematics."""

    def __init__(self, model_path: Path | str | None = None, meshes: str = DEFAULT_MESHES) -> None:
        if model_path is None:
            from skillmotion_io.assets import robot_model_path

            model_path = robot_model_path(DEFAULT_PROFILE)
        self.model_path = Path(model_path)
        self.robot: RobotModel = load_robot(str(self.model_path), meshes)
        self._data = mujoco.MjData(self.robot.model)

    @property
    def body_names(self) -> tuple[str, ...]:
        return self.robot.body_names

    def body_poses(self, joint_names: Sequence[str], joint_pos: np.ndarray, root_pos: np.ndarray,
                   root_quat_wxyz: np.ndarray) -> BodyPoses:
        """Forward kinematics of T frames; joints the model lacks are ignored, missing ones stay at qpos0."""
        robot, data, model = self.robot, self._data, self.robot.model
        pairs = [(i, robot.joint_qpos[n]) for i, n in enumerate(joint_names) if n in robot.joint_qpos]
        src = np.array([i for i, _ in pairs], dtype=np.int64)
        adr = np.array([a for _, a in pairs], dtype=np.int64)
        q = np.asarray(joint_pos, dtype=np.float64)
        rp = np.asarray(root_pos, dtype=np.float64)
        rq = np.asarray(root_quat_wxyz, dtype=np.float64)
        norm = np.linalg.norm(rq, axis=1, keepdims=True)
        rq = np.where(norm > 0, rq / np.where(norm > 0, norm, 1.0), np.array([1.0, 0.0, 0.0, 0.0]))
        # NaN (a step after a physics failure) would poison every body: hold the last finite pose.
        T, nb = q.shape[0], model.nbody - 1
        pos, quat = np.empty((T, nb, 3)), np.empty((T, nb, 4))
        qpos = model.qpos0.copy()
        for t in range(T):
            if robot.root_qpos is not None and np.isfinite(rp[t]).all() and np.isfinite(rq[t]).all():
                a = robot.root_qpos
                qpos[a:a + 3], qpos[a + 3:a + 7] = rp[t], rq[t]
            if src.size:
                row = q[t, src]
                ok = np.isfinite(row)
                qpos[adr[ok]] = row[ok]
            data.qpos[:] = qpos
            mujoco.mj_kinematics(model, data)
            pos[t], quat[t] = data.xpos[1:], data.xquat[1:]
        return BodyPoses(self.body_names, pos, quat[..., [1, 2, 3, 0]])

    def log_figure(self, rec: Recorder, *, ghost: bool = False) -> None:
        """The static meshes (or body shapes) under ``robot/``, and a ghost's tint under ``reference/``."""
        log_figure(rec.log, self.robot, ghost=ghost)

    def send_figure(self, rec: Recorder, index: Sequence[rr.TimeColumn], poses: BodyPoses,
                    ghost: BodyPoses | None = None) -> None:
        """One ``Transform3D`` column per body (world poses) and, with a ghost, its instance poses."""
        send_figure(rec.send, index, self.robot, poses, ghost)


def log_world(rec: Recorder, xy: np.ndarray) -> None:
    """Z-up world and a floor slab just larger than the ground the motion covers (``xy``: (N, 2)).

    A fixed 20 m floor would make the viewer's automatic camera frame the floor, not the robot.
    """
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    finite = xy[np.isfinite(xy).all(axis=1)] if len(xy) else np.zeros((1, 2))
    if not len(finite):
        finite = np.zeros((1, 2))
    lo, hi = finite.min(axis=0) - FLOOR_MARGIN_M, finite.max(axis=0) + FLOOR_MARGIN_M
    center, half = (lo + hi) / 2, (hi - lo) / 2
    rec.log("floor", rr.Boxes3D(centers=[[center[0], center[1], -0.005]], half_sizes=[[half[0], half[1], 0.005]],
                                colors=[rgba8(FLOOR_RGBA)], fill_mode=rr.components.FillMode.Solid), static=True)


def send_feet(rec: Recorder, entity: str, index: Sequence[rr.TimeColumn], poses: BodyPoses,
              contacts: np.ndarray, confidence: np.ndarray | None = None) -> None:
    """Foot contacts in 3D: a disc under each foot, green on the floor, grey in the air, sized by confidence."""
    feet = [f for f in FEET if f in poses.names]
    if len(feet) != 2:
        return
    T = poses.pos.shape[0]
    xy = np.stack([poses.of(f)[0] for f in feet], axis=1).copy()  # (T, 2, 3)
    xy[..., 2] = 0.005
    on = np.nan_to_num(np.asarray(contacts, dtype=np.float64)) > 0.5
    colors = np.where(on[..., None], np.array(CONTACT_RGBA, np.uint8), np.array(AIR_RGBA, np.uint8))
    conf = np.ones((T, 2)) if confidence is None else np.nan_to_num(np.asarray(confidence, dtype=np.float64))
    radii = (0.03 + 0.05 * np.clip(conf, 0, 1)).astype(np.float32)
    rec.send(entity, index, rr.Points3D.columns(positions=xy.reshape(-1, 3).astype(np.float32),
                                                colors=colors.reshape(-1, 4),
                                                radii=radii.reshape(-1)).partition([2] * T))
