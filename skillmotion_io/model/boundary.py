"""b_in / b_out: where a skill may be entered and left, and the motion state there.

The profile holds position, velocity and acceleration at the boundary frame so a
composer can build C2 (quintic) seams without reopening the arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_io.model.trajectory import Trajectory

DEFAULT_WINDOW_S = 0.5


def _floats(values: Any) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(values).ravel())


@dataclass(frozen=True, kw_only=True)
class BoundaryProfile(JsonRecord, coerce="read"):
    frame: int
    joint_pos: tuple[float, ...]
    joint_vel: tuple[float, ...]
    joint_acc: tuple[float, ...]
    root_height: float
    root_lin_vel_heading: tuple[float, float, float]
    root_yaw_rate: float
    contacts: tuple[float, float]
    contact_confidence: tuple[float, float]
    mean_joint_speed: float
    mean_root_speed: float


@dataclass(frozen=True, kw_only=True)
class ExitFeasibility(JsonRecord, coerce="read"):
    """Whether a tracker survives leaving the skill into standing, measured in simulation.

    Some clips pass when run alone only because they stop (a jump's landing); run on
    into a transition and standing they fall. The composer must not splice out of
    such a state: it uses ``latest_feasible_frame`` instead of the last frame.
    """

    feasible: bool  # leaving at the last frame survives
    latest_feasible_frame: int | None  # the latest frame checked from which leaving survives; None: none did
    tracker: str
    transition_s: float
    stand_s: float
    checked_frames: tuple[int, ...] = field(metadata=codec(missing=()))


@dataclass(frozen=True, kw_only=True)
class Boundary(JsonRecord, coerce="read"):
    """A half-open frame window [start, end) with candidate splice frames inside it."""

    window: tuple[int, int]
    candidates: tuple[int, ...]
    profile: BoundaryProfile
    # exits only, once a trackability check has run
    feasibility: ExitFeasibility | None = field(default=None, metadata=codec(omit="none"))


@dataclass(frozen=True, kw_only=True)
class BoundaryPair(JsonRecord):
    entry: Boundary
    exit: Boundary


def profile_at(traj: Trajectory, frame: int, window: tuple[int, int]) -> BoundaryProfile:
    """The motion state of ``traj`` at ``frame`` plus speed means over ``window``."""
    dt = 1.0 / traj.fps
    q = np.asarray(traj.joint_pos, dtype=np.float64)
    qd = np.asarray(traj.joint_vel, dtype=np.float64)
    lo, hi = max(frame - 1, 0), min(frame + 2, traj.num_frames)
    qdd = np.gradient(qd[lo:hi], dt, axis=0)[frame - lo]
    quat = traj.root_quat_wxyz()
    v_world = traj.root_lin_vel_world()
    heading = rotations.yaw_quat(rotations.yaw(quat[frame]))
    v_heading = rotations.quat_rotate_inverse(heading, v_world[frame])
    w_world = traj.root_ang_vel_world()
    s, e = window
    return BoundaryProfile(
        frame=int(frame),
        joint_pos=_floats(q[frame]), joint_vel=_floats(qd[frame]), joint_acc=_floats(qdd),
        root_height=float(traj.root_pos[frame, 2]),
        root_lin_vel_heading=_floats(v_heading),  # type: ignore[arg-type]
        root_yaw_rate=float(w_world[frame, 2]),
        contacts=_floats(traj.contacts[frame]),  # type: ignore[arg-type]
        contact_confidence=_floats(traj.contact_confidence[frame]),  # type: ignore[arg-type]
        mean_joint_speed=float(np.mean(np.abs(qd[s:e]))),
        mean_root_speed=float(np.mean(np.linalg.norm(v_world[s:e], axis=-1))),
    )


def compute_boundaries(traj: Trajectory, *, window_s: float = DEFAULT_WINDOW_S) -> BoundaryPair:
    """Entry and exit windows of ``window_s`` seconds (at most half the clip each).

    Candidates are spaced about 0.1 s apart and always include the outermost frame.
    """
    T = traj.num_frames
    width = int(min(max(round(window_s * traj.fps), 1), max(T // 2, 1)))
    stride = max(1, round(traj.fps / 10.0))
    entry_window = (0, width)
    exit_window = (T - width, T)
    entry_candidates = tuple(range(0, width, stride))
    exit_candidates = tuple(sorted(set(range(T - 1, T - width - 1, -stride))))
    return BoundaryPair(
        entry=Boundary(window=entry_window, candidates=entry_candidates,
                       profile=profile_at(traj, 0, entry_window)),
        exit=Boundary(window=exit_window, candidates=exit_candidates,
                      profile=profile_at(traj, T - 1, exit_window)),
    )
