"""τ: the per-frame arrays of a skill and the metadata that makes them unambiguous."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.spec_resources import array_names

CANONICAL_FPS = 30.0
DEFAULT_CONTACT_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link")
UNITS = {"joint_pos": "rad", "joint_vel": "rad/s", "root_pos": "m", "root_lin_vel": "m/s",
         "root_ang_vel": "rad/s"}
UNITS_WITH_BODIES = {**UNITS, "body_pos": "m"}


@dataclass(frozen=True, kw_only=True, eq=False)
class Trajectory:
    """T frames at ``fps`` Hz; shapes and units as in spec/arrays.json.

    Arrays are kept exactly as stored (dtype and quaternion order included) so that
    codec round trips are bit-identical; use :meth:`root_quat_wxyz` for computation.
    """

    fps: float
    joint_names: tuple[str, ...]
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    root_pos: np.ndarray
    root_quat: np.ndarray
    root_lin_vel: np.ndarray
    root_ang_vel: np.ndarray
    contacts: np.ndarray
    contact_confidence: np.ndarray
    quaternion_order: str = "wxyz"
    root_lin_vel_frame: str = "world"
    root_ang_vel_frame: str = "world"
    contact_bodies: tuple[str, str] = DEFAULT_CONTACT_BODIES
    body_names: tuple[str, ...] | None = None
    body_pos: np.ndarray | None = None
    body_quat: np.ndarray | None = None
    _checksum: list[str] = field(default_factory=list, repr=False)

    @property
    def num_frames(self) -> int:
        return int(self.joint_pos.shape[0])

    @property
    def num_joints(self) -> int:
        return int(self.joint_pos.shape[1])

    @property
    def duration_s(self) -> float:
        return (self.num_frames - 1) / self.fps

    @property
    def dtype(self) -> str:
        return str(self.joint_pos.dtype)

    def root_quat_wxyz(self) -> np.ndarray:
        return rotations.to_wxyz(np.asarray(self.root_quat, dtype=np.float64), self.quaternion_order)

    def root_lin_vel_world(self) -> np.ndarray:
        v = np.asarray(self.root_lin_vel, dtype=np.float64)
        if self.root_lin_vel_frame == "world":
            return v
        return rotations.quat_rotate(self.root_quat_wxyz(), v)

    def root_ang_vel_world(self) -> np.ndarray:
        w = np.asarray(self.root_ang_vel, dtype=np.float64)
        if self.root_ang_vel_frame == "world":
            return w
        return rotations.quat_rotate(self.root_quat_wxyz(), w)

    def arrays(self) -> dict[str, np.ndarray]:
        """The present arrays in spec order."""
        out = {}
        for name in array_names():
            value = getattr(self, name)
            if value is not None:
                out[name] = value
        return out

    def content_sha256(self) -> str:
        """SHA-256 over the arrays in spec order (SPEC.md section 4.4); cached."""
        if not self._checksum:
            self._checksum.append(content_sha256(self.arrays()))
        return self._checksum[0]

    def known_checksum(self, checksum: str) -> None:
        """Record ``checksum`` as the arrays' content checksum, for a reader that has just checked it against
        these very arrays (so that nothing hashes them again)."""
        self._checksum[:] = [checksum]

    def to_dict(self) -> dict[str, Any]:
        meta: dict[str, Any] = {
            "fps": float(self.fps),
            "num_frames": self.num_frames,
            "joint_names": list(self.joint_names),
            "quaternion_order": self.quaternion_order,
            "world_frame": "z_up",
            "root_lin_vel_frame": self.root_lin_vel_frame,
            "root_ang_vel_frame": self.root_ang_vel_frame,
            "contact_bodies": list(self.contact_bodies),
            "dtype": self.dtype,
            "units": dict(UNITS_WITH_BODIES if self.body_names else UNITS),
            "content_sha256": self.content_sha256(),
        }
        if self.body_names is not None:
            meta["body_names"] = list(self.body_names)
        return meta

    @classmethod
    def from_dict(cls, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Trajectory:
        body_names = meta.get("body_names")
        return cls(
            fps=float(meta["fps"]),
            joint_names=tuple(meta["joint_names"]),
            quaternion_order=meta["quaternion_order"],
            root_lin_vel_frame=meta["root_lin_vel_frame"],
            root_ang_vel_frame=meta["root_ang_vel_frame"],
            contact_bodies=tuple(meta["contact_bodies"]),  # type: ignore[arg-type]
            body_names=tuple(body_names) if body_names is not None else None,
            **{name: arrays.get(name) for name in array_names()},  # type: ignore[arg-type]
        )

    def with_arrays(self, **changes: Any) -> Trajectory:
        """A copy with some fields replaced (the checksum is recomputed lazily)."""
        return replace(self, _checksum=[], **changes)


def content_sha256(arrays: dict[str, np.ndarray]) -> str:
    """Hash name, dtype, shape and little-endian C-order bytes of each array, in spec order."""
    h = hashlib.sha256()
    for name in array_names():
        if name not in arrays or arrays[name] is None:
            continue
        a = np.ascontiguousarray(arrays[name])
        a = a.astype(a.dtype.newbyteorder("<"), copy=False)
        h.update(f"{name}:{a.dtype.str}:{','.join(map(str, a.shape))};".encode())
        h.update(a.tobytes())
    return h.hexdigest()
