"""NPZ exporters: the BeyondMimic/mjlab motion file and holosoma's qpos layout.

Each writes exactly the keys its converter in :mod:`skillmotion_io.converters.npz_formats`
reads (and the keys the projects' own loaders read), with body states from forward
kinematics of the mjlab G1 model in its body order (MuJoCo depth first, body 0 the pelvis).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skillmotion_io.atomic import atomic_file
from skillmotion_io.exporters.base import COMMON_DROPS
from skillmotion_io.exporters.sampling import SampledExporter, SampledMotion, rate_array
from skillmotion_io.model.asset import SkillAsset


def _save_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``numpy.savez`` (uncompressed, as mjlab writes it) into a temporary sibling renamed into place."""
    with atomic_file(path) as tmp, open(tmp, "wb") as fh:  # a file object: savez adds no ".npz" to it
        np.savez(fh, **arrays)  # type: ignore[arg-type]


class BeyondMimicNpzExporter(SampledExporter):
    """mjlab's tracking-task motion file, the layout ``mjlab.scripts.csv_to_npz`` writes."""

    format_id = "beyondmimic-npz"
    description = ("BeyondMimic/mjlab motion NPZ: fps (1,), joint_pos and joint_vel (T, 29), body_pos_w, "
                   "body_quat_w (w,x,y,z), body_lin_vel_w, body_ang_vel_w (T, 30, 3|4) for the 30 bodies of "
                   "the mjlab G1 in its order, body 0 the pelvis; float32; 50 Hz unless --fps")
    suffix = ".npz"
    default_fps = 50.0  # mjlab's tracking task runs its policy at 50 Hz and csv_to_npz writes 50 Hz
    drops = (*COMMON_DROPS, "joint and body names (the order is the mjlab G1's, implicit)")

    def write_motion(self, asset: SkillAsset, m: SampledMotion, path: Path) -> tuple[Path, ...]:
        bodies = m.body_states()
        assert bodies.lin_vel is not None and bodies.ang_vel is not None
        f32 = np.float32
        _save_npz(path, {"fps": rate_array(m.fps), "joint_pos": m.joint_pos.astype(f32),
                         "joint_vel": m.joint_vel.astype(f32), "body_pos_w": bodies.pos.astype(f32),
                         "body_quat_w": bodies.quat_wxyz.astype(f32), "body_lin_vel_w": bodies.lin_vel.astype(f32),
                         "body_ang_vel_w": bodies.ang_vel.astype(f32)})
        return ()


class HolosomaNpzExporter(SampledExporter):
    """holosoma's whole-body-tracking motion file: the MuJoCo qpos and qvel, names, body states."""

    format_id = "holosoma-npz"
    description = ("holosoma NPZ: fps (1,), joint_pos (T, 36) = qpos (root xyz, root quaternion w,x,y,z, 29 "
                   "joints), joint_vel (T, 35) = root linear and angular velocity (world frame) and joint "
                   "velocities, joint_names, body_names ('world' first, then the 30 bodies of the mjlab G1), "
                   "body_pos_w, body_quat_w, body_lin_vel_w, body_ang_vel_w; float64; 50 Hz unless --fps")
    suffix = ".npz"
    default_fps = 50.0  # holosoma's motion files are 50 Hz
    drops = (*COMMON_DROPS, "the bodies of holosoma's own model that the mjlab G1 lacks (hand, toe, sphere "
                            "and contour links): body_names lists the bodies written")

    def write_motion(self, asset: SkillAsset, m: SampledMotion, path: Path) -> tuple[Path, ...]:
        bodies = m.body_states()
        assert bodies.lin_vel is not None and bodies.ang_vel is not None
        T = m.num_frames

        def with_world(values: np.ndarray, fill: tuple[float, ...]) -> np.ndarray:
            world = np.broadcast_to(np.asarray(fill, dtype=np.float64), (T, 1, len(fill)))
            return np.concatenate([world, values], axis=1)

        _save_npz(path, {
            "fps": rate_array(m.fps),
            "joint_pos": np.concatenate([m.root_pos, m.root_quat_wxyz, m.joint_pos], axis=1),
            "joint_vel": np.concatenate([m.root_lin_vel, m.root_ang_vel, m.joint_vel], axis=1),
            "body_pos_w": with_world(bodies.pos, (0.0, 0.0, 0.0)),
            "body_quat_w": with_world(bodies.quat_wxyz, (1.0, 0.0, 0.0, 0.0)),
            "body_lin_vel_w": with_world(bodies.lin_vel, (0.0, 0.0, 0.0)),
            "body_ang_vel_w": with_world(bodies.ang_vel, (0.0, 0.0, 0.0)),
            "joint_names": np.array(m.joint_names), "body_names": np.array(("world", *bodies.names)),
        })
        return ()
