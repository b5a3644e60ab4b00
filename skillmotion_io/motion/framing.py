"""Re-framing a motion so that it starts at the world origin facing +x.

Converters and segmentation both do it; the removed planar offset and heading are
returned so the caller can keep them in provenance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillmotion_io import rotations


@dataclass(frozen=True, eq=False)
class Reframed:
    root_pos: np.ndarray
    root_quat_wxyz: np.ndarray
    body_pos: np.ndarray | None
    body_quat_wxyz: np.ndarray | None
    removed_offset: np.ndarray  # (2,) planar position of the first frame, m
    removed_heading: float  # yaw of the first frame, rad


def start_at_origin(root_pos: np.ndarray, root_quat_wxyz: np.ndarray, body_pos: np.ndarray | None = None,
                    body_quat_wxyz: np.ndarray | None = None) -> Reframed:
    """Shift the first frame's planar position to the origin and rotate its heading to +x."""
    heading = float(rotations.yaw(root_quat_wxyz[0]))
    unyaw = rotations.yaw_quat(-heading)
    offset = np.array(root_pos[0, :2], dtype=np.float64)

    def move(pos: np.ndarray) -> np.ndarray:
        shifted = np.array(pos, dtype=np.float64)
        shifted[..., :2] -= offset
        return rotations.quat_rotate(np.broadcast_to(unyaw, shifted.shape[:-1] + (4,)), shifted)

    def turn(quat: np.ndarray) -> np.ndarray:
        return rotations.quat_mul(np.broadcast_to(unyaw, quat.shape), quat)

    return Reframed(root_pos=move(root_pos), root_quat_wxyz=turn(root_quat_wxyz),
                    body_pos=None if body_pos is None else move(body_pos),
                    body_quat_wxyz=None if body_quat_wxyz is None else turn(body_quat_wxyz),
                    removed_offset=offset, removed_heading=heading)
