"""A library asset prepared for composition: arrays as float64, states at its splice candidates.

Feasible exits follow the admission gate's exit check (``boundary.exit.feasibility``):
when leaving at the last frame was not survivable, only frames up to the latest
feasible one are offered; when none was, the clip cannot be left at all.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np

from composer.cost import BoundaryState
from skillmotion_io import rotations
from skillmotion_io.model import SkillAsset


class Clip:
    def __init__(self, asset: SkillAsset) -> None:
        self.asset = asset
        traj = asset.trajectory
        self.fps = traj.fps
        self.n = traj.num_frames
        self.q = np.asarray(traj.joint_pos, dtype=np.float64)
        self.qd = np.asarray(traj.joint_vel, dtype=np.float64)
        self.qdd = np.gradient(self.qd, 1.0 / self.fps, axis=0) if self.n > 1 else np.zeros_like(self.qd)
        self.pos = np.asarray(traj.root_pos, dtype=np.float64)
        self.quat = traj.root_quat_wxyz()
        self.vel = traj.root_lin_vel_world()
        self.acc = np.gradient(self.vel, 1.0 / self.fps, axis=0) if self.n > 1 else np.zeros_like(self.vel)
        self.yaw = np.unwrap(rotations.yaw(self.quat))
        self.yaw_rate = np.gradient(self.yaw, 1.0 / self.fps) if self.n > 1 else np.zeros(self.n)
        self.contacts = np.asarray(traj.contacts, dtype=np.float64)
        self.confidence = np.asarray(traj.contact_confidence, dtype=np.float64)
        self._states: dict[int, BoundaryState] = {}
        self.cache: dict[tuple, Any] = {}  # derived per-clip arrays (composer modules fill it)

    @property
    def id(self) -> str:
        return self.asset.id

    @property
    def label(self) -> str:
        return self.asset.semantic.label

    def state(self, frame: int) -> BoundaryState:
        """The boundary state at ``frame`` (as ``cost.state_at``, from the cached arrays)."""
        if frame not in self._states:
            self._states[frame] = BoundaryState(
                q=self.q[frame], qd=self.qd[frame], qdd=self.qdd[frame], height=float(self.pos[frame, 2]),
                v_heading=self.velocity_local(frame), contacts=self.contacts[frame],
                confidence=self.confidence[frame])
        return self._states[frame]

    def future_features(self, horizons: tuple[float, ...]) -> np.ndarray:
        """(n, 2 len(horizons)) future planar root offsets in each frame's heading frame (motion matching)."""
        key = ("future", horizons)
        if key not in self.cache:
            frames = np.arange(self.n)
            out = []
            c, s = np.cos(self.yaw), np.sin(self.yaw)
            for h in horizons:
                k = np.minimum(frames + int(round(h * self.fps)), self.n - 1)
                d = self.pos[k, :2] - self.pos[:, :2]
                out.append(np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1))
            self.cache[key] = np.concatenate(out, axis=1)
        return self.cache[key]

    @cached_property
    def entry_frames(self) -> tuple[int, ...]:
        return tuple(self.asset.boundary.entry.candidates)

    @cached_property
    def exit_frames(self) -> tuple[int, ...]:
        """Exit candidates the physical check allows (all of them when no check ran)."""
        frames = tuple(self.asset.boundary.exit.candidates)
        feas = self.asset.boundary.exit.feasibility
        if feas is None or feas.feasible:
            return frames
        if feas.latest_feasible_frame is None:
            return ()
        allowed = tuple(f for f in frames if f <= feas.latest_feasible_frame)
        return allowed or (feas.latest_feasible_frame,)

    def velocity_local(self, frame: int) -> np.ndarray:
        """Root velocity at ``frame`` in that frame's heading frame (alignment-invariant)."""
        return rotations.quat_rotate_inverse(rotations.yaw_quat(self.yaw[frame]), self.vel[frame])
