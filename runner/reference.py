"""The reference a tracker follows, sampled at any time from a 30 Hz trajectory.

Joints and positions interpolate linearly, the root orientation by slerp; stored
velocities (finite differences at the clip's own rate) interpolate linearly, as the
trackers were trained. Past the end the last frame holds with zero velocity.

How low each collision geometry reaches in every frame (for the fall check: which
parts the reference itself puts on the floor) comes from one forward-kinematics pass
over the clip, run on first use: about 7.5 us a frame (1.6 ms for 219 frames, 4.3 ms
for 575, measured), and never in an episode where only the feet touch the floor.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.kinematics import kinematics_for
from skillmotion_io.model import SkillAsset, Trajectory
from skillmotion_runner.g1_constants import JOINT_NAMES, PROFILE
from skillmotion_runner.records import Segment

MEMO_SIZE = 8


@dataclass(frozen=True, eq=False)
class RefState:
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    root_pos: np.ndarray
    root_quat: np.ndarray  # w,x,y,z
    root_lin_vel: np.ndarray  # world
    root_ang_vel: np.ndarray  # world
    frame: int  # nearest reference frame at or before this time


def segments_of(asset: SkillAsset) -> tuple[Segment, ...] | None:
    """The segment table of a composed asset (skills, seams, bridges), or None for a plain skill."""
    comp = asset.semantic.provenance.composition
    if comp is None:
        return None
    return tuple(Segment(name=s.name, kind=s.kind, start_frame=s.start_frame, end_frame=s.end_frame)
                 for s in comp.segments)


class Reference:
    """A trajectory in the runner's joint order, with the segments it is made of."""

    @classmethod
    def of_asset(cls, asset: SkillAsset, name: str | None = None) -> Reference:
        """The asset's trajectory with its segment table and, per segment, the asset it plays."""
        ref = cls(asset.trajectory, name or asset.id, segments_of(asset))
        comp = asset.semantic.provenance.composition
        ref.asset_ids = tuple(s.asset_id for s in comp.segments) if comp is not None else (asset.id,)
        return ref

    def __init__(self, traj: Trajectory, name: str, segments: tuple[Segment, ...] | None = None) -> None:
        index = {n: i for i, n in enumerate(traj.joint_names)}
        cols = [index.get(n) for n in JOINT_NAMES]
        q = np.asarray(traj.joint_pos, dtype=np.float64)
        qd = np.asarray(traj.joint_vel, dtype=np.float64)
        self.joint_pos = np.stack([q[:, c] if c is not None else np.zeros(len(q)) for c in cols], axis=1)
        self.joint_vel = np.stack([qd[:, c] if c is not None else np.zeros(len(q)) for c in cols], axis=1)
        self.root_pos = np.asarray(traj.root_pos, dtype=np.float64)
        self.root_quat = traj.root_quat_wxyz()
        self.root_lin_vel = traj.root_lin_vel_world()
        self.root_ang_vel = traj.root_ang_vel_world()
        self.fps = traj.fps
        self.num_frames = traj.num_frames
        self.name = name
        self.segments = segments or (Segment(name=name, kind="skill", start_frame=0, end_frame=traj.num_frames),)
        self.asset_ids: tuple[str | None, ...] = (None,) * len(self.segments)  # per segment: the asset it plays
        self._memo: dict[int, RefState] = {}
        self.segment_of_frame = np.zeros(self.num_frames, dtype=np.int64)
        for i, s in enumerate(self.segments):
            self.segment_of_frame[s.start_frame:s.end_frame] = i

    @property
    def duration_s(self) -> float:
        return (self.num_frames - 1) / self.fps

    @cached_property
    def _geom_low_z(self) -> tuple[np.ndarray, tuple[str, ...]]:
        """(T, G) lowest point of each collision geom (the clip's world z) and the G geom names."""
        kin = kinematics_for(PROFILE)
        low, _ = kin.sweep(kin.qpos(JOINT_NAMES, self.joint_pos, self.root_pos, self.root_quat))
        return low, kin.geometry.geom_names

    def lowest_z(self, frame: int) -> dict[str, float]:
        """Each collision geom's lowest point (by geom name) at ``frame`` or the next, whichever is lower."""
        low, names = self._geom_low_z
        return dict(zip(names, low[frame:frame + 2].min(axis=0).tolist()))

    def at(self, t: float) -> RefState:
        """The reference at time ``t`` (memoised: trackers and the runner ask for the same instants)."""
        key = round(t * 1e9)
        hit = self._memo.get(key)
        if hit is None:
            hit = self._at(t)
            if len(self._memo) >= MEMO_SIZE:
                self._memo.pop(next(iter(self._memo)))
            self._memo[key] = hit
        return hit

    def _at(self, t: float) -> RefState:
        x = min(max(t, 0.0), self.duration_s) * self.fps
        i = min(int(np.floor(x)), self.num_frames - 1)
        j = min(i + 1, self.num_frames - 1)
        a = x - i
        moving = t <= self.duration_s
        lerp = lambda arr: (1 - a) * arr[i] + a * arr[j]  # noqa: E731
        quat = rotations.slerp(self.root_quat[i], self.root_quat[j], np.asarray(a)) if j != i else self.root_quat[i]
        zero = np.zeros(3)
        return RefState(joint_pos=lerp(self.joint_pos),
                        joint_vel=lerp(self.joint_vel) if moving else np.zeros(len(JOINT_NAMES)),
                        root_pos=lerp(self.root_pos), root_quat=np.asarray(quat).reshape(4),
                        root_lin_vel=lerp(self.root_lin_vel) if moving else zero,
                        root_ang_vel=lerp(self.root_ang_vel) if moving else zero, frame=i)
