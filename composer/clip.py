"""A library asset prepared for composition: arrays as float64, states at its splice candidates.

A clip is built from a loaded asset, or from its index entry and its stored boundary
profile (:meth:`Clip.indexed`): ranking it as a successor reads only the profile, and its
frames are read on first use, when it is spliced. Both give the same states, bit for bit
(``skillmotion_io.motion.motion_state`` computes them for the library and for loaded clips).

Feasible exits follow the admission gate's exit check (``boundary.exit.feasibility``):
when leaving at the last frame was not survivable, only frames up to the latest
feasible one are offered; when none was, the clip cannot be left at all. That field holds one
tracker's check; ``skillmotion_composer.evidence.feasible_exits`` applies the same rule to the executing tracker's
own ``latest_feasible_exit_frame`` where its evidence records one.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from functools import cached_property
from typing import Any

import numpy as np

from skillmotion_composer.cost import STATE_FIELDS, BoundaryState
from skillmotion_composer.errors import CompositionError
from skillmotion_io.model import SkillAsset
from skillmotion_io.model.boundary import BoundaryPair
from skillmotion_io.model.execution import ExecutionDescriptor
from skillmotion_io.motion.motion_state import CandidateProfile, MotionFeatures

ARRAYS = ("q", "qd", "qdd", "pos", "quat", "vel", "acc", "yaw", "yaw_rate", "contacts", "confidence")


def exits_up_to(candidates: Sequence[int], latest: int | None) -> tuple[int, ...]:
    """The exit candidates at or before ``latest``, the latest frame leaving survived from (None: none
    did, so no exit); with no candidate that early, ``latest`` itself (SPEC.md section 6)."""
    if latest is None:
        return ()
    allowed = tuple(int(f) for f in candidates if f <= latest)
    return allowed or (int(latest),)


class Clip:
    # per-frame float64 arrays (``MotionFeatures``); an indexed clip reads its frames when one is first used
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray
    contacts: np.ndarray
    confidence: np.ndarray

    def __init__(self, asset: SkillAsset) -> None:
        traj = asset.trajectory
        self._meta: Mapping[str, Any] | None = None
        self._load: Callable[[], SkillAsset] | None = None
        self._asset: SkillAsset | None = None
        self._boundary: BoundaryPair | None = None
        self._execution: ExecutionDescriptor | None = None
        self.id, self.label, self.fps, self.n = asset.id, asset.semantic.label, traj.fps, traj.num_frames
        self.joint_names = traj.joint_names
        self._states: dict[int, BoundaryState] = {}
        self.cache: dict[tuple, Any] = {}  # derived per-clip arrays (composer modules fill it)
        self._attach(asset)

    @classmethod
    def indexed(cls, metadata: Mapping[str, Any], profile: CandidateProfile, load: Callable[[], SkillAsset]) -> Clip:
        """A clip known by its index entry and boundary profile; ``load`` reads the asset when its frames
        are needed (its checksum must be the one ``metadata`` records)."""
        self = cls.__new__(cls)
        traj = metadata["trajectory"]
        self._meta, self._load, self._asset = metadata, load, None
        self._boundary, self._execution = None, None
        self.id, self.label = metadata["id"], metadata["semantic"]["label"]
        self.fps, self.n = float(traj["fps"]), int(traj["num_frames"])
        self.joint_names = tuple(traj["joint_names"])
        self._states, self.cache = {}, {}
        self.__dict__["profile"] = profile
        return self

    def _attach(self, asset: SkillAsset) -> None:
        self._asset = asset
        f = MotionFeatures.of(asset.trajectory)
        self._features = f
        for name in ARRAYS:
            setattr(self, name, getattr(f, name))

    def __getattr__(self, name: str) -> Any:  # only reached for attributes not set yet: an indexed clip's frames
        if name in ARRAYS and self.__dict__.get("_asset") is None and self.__dict__.get("_load") is not None:
            self._attach(self._read())
            return getattr(self, name)
        raise AttributeError(name)

    def _read(self) -> SkillAsset:
        assert self._load is not None and self._meta is not None
        asset = self._load()
        expected = self._meta["trajectory"].get("content_sha256")
        if asset.id != self.id or asset.trajectory.content_sha256() != expected:
            raise CompositionError(f"asset {self.id!r} changed in the library while it was being composed "
                                   "(its frames no longer match its index entry): compose again", field="library")
        return asset

    @property
    def asset(self) -> SkillAsset:
        """The asset (reads the frames of an indexed clip)."""
        if self._asset is None:
            self._attach(self._read())
        assert self._asset is not None
        return self._asset

    @property
    def features(self) -> MotionFeatures:
        """The per-frame arrays (reads the frames of an indexed clip)."""
        if self._asset is None:
            self._attach(self._read())
        return self._features

    @property
    def loaded(self) -> bool:
        return self._asset is not None

    @property
    def boundary(self) -> BoundaryPair:
        """The boundary descriptors (an indexed clip parses them from its entry on first use)."""
        if self._asset is not None:
            return self._asset.boundary
        if self._boundary is None:
            assert self._meta is not None
            self._boundary = BoundaryPair.from_dict(self._meta["boundary"])
        return self._boundary

    @property
    def execution(self) -> ExecutionDescriptor:
        if self._asset is not None:
            return self._asset.execution
        if self._execution is None:
            assert self._meta is not None
            self._execution = ExecutionDescriptor.from_dict(self._meta["execution"])
        return self._execution

    @cached_property
    def profile(self) -> CandidateProfile:
        """The state at each entry candidate: stored in the index, or computed from the loaded frames."""
        return CandidateProfile.of(self._features, self.entry_frames)

    def state(self, frame: int) -> BoundaryState:
        """The boundary state at ``frame``: from the profile at an entry candidate of a clip not read yet,
        else from the frames."""
        if frame not in self._states:
            k = None if self.loaded else self.profile.row(frame)
            if k is not None:
                p = self.profile
                self._states[frame] = BoundaryState(q=p.q[k], qd=p.qd[k], qdd=p.qdd[k], height=float(p.height[k]),
                                                    v_heading=p.v_heading[k], contacts=p.contacts[k],
                                                    confidence=p.confidence[k])
            else:
                self._states[frame] = BoundaryState(
                    q=self.q[frame], qd=self.qd[frame], qdd=self.qdd[frame], height=float(self.pos[frame, 2]),
                    v_heading=self.velocity_local(frame), contacts=self.contacts[frame],
                    confidence=self.confidence[frame])
        return self._states[frame]

    def entry_stack(self) -> dict[str, np.ndarray]:
        """The states at every entry candidate stacked (``cost.stack_states`` of them), from the profile."""
        p = self.profile
        return dict(zip(STATE_FIELDS, (p.q, p.qd, p.height[:, None], p.v_heading, p.contacts, p.confidence)))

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
        if self._meta is not None:  # without parsing the descriptors
            return tuple(int(f) for f in self._meta["boundary"]["entry"]["candidates"])
        return tuple(self.boundary.entry.candidates)

    @cached_property
    def exit_frames(self) -> tuple[int, ...]:
        """Exit candidates the physical check of ``boundary.exit.feasibility`` allows (all of them when no
        check ran); ``skillmotion_composer.evidence.feasible_exits`` reads the executing tracker's own check first."""
        feas = self.boundary.exit.feasibility
        if feas is None or feas.feasible:
            return tuple(self.boundary.exit.candidates)
        return exits_up_to(self.boundary.exit.candidates, feas.latest_feasible_frame)

    def velocity_local(self, frame: int) -> np.ndarray:
        """Root velocity at ``frame`` in that frame's heading frame (alignment-invariant)."""
        return self.features.heading_velocity(frame)
