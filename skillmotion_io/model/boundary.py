"""b_in / b_out: where a skill may be entered and left, and the motion state there.

The profile holds position, velocity and acceleration at the boundary frame so a
composer can build C2 (quintic) seams without reopening the arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.model.trajectory import Trajectory

DEFAULT_WINDOW_S = 0.5


def _floats(values: Any) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(values).ravel())


@dataclass(frozen=True, kw_only=True)
class BoundaryProfile:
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

    def to_dict(self) -> dict[str, Any]:
        return {
            "frame": self.frame, "joint_pos": list(self.joint_pos), "joint_vel": list(self.joint_vel),
            "joint_acc": list(self.joint_acc), "root_height": self.root_height,
            "root_lin_vel_heading": list(self.root_lin_vel_heading), "root_yaw_rate": self.root_yaw_rate,
            "contacts": list(self.contacts), "contact_confidence": list(self.contact_confidence),
            "mean_joint_speed": self.mean_joint_speed, "mean_root_speed": self.mean_root_speed,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BoundaryProfile:
        return cls(
            frame=int(d["frame"]), joint_pos=_floats(d["joint_pos"]), joint_vel=_floats(d["joint_vel"]),
            joint_acc=_floats(d["joint_acc"]), root_height=float(d["root_height"]),
            root_lin_vel_heading=_floats(d["root_lin_vel_heading"]),  # type: ignore[arg-type]
            root_yaw_rate=float(d["root_yaw_rate"]), contacts=_floats(d["contacts"]),  # type: ignore[arg-type]
            contact_confidence=_floats(d["contact_confidence"]),  # type: ignore[arg-type]
            mean_joint_speed=float(d["mean_joint_speed"]), mean_root_speed=float(d["mean_root_speed"]),
        )


@dataclass(frozen=True, kw_only=True)
class ExitFeasibility:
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
    checked_frames: tuple[int, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"feasible": self.feasible, "latest_feasible_frame": self.latest_feasible_frame,
                "tracker": self.tracker, "transition_s": self.transition_s, "stand_s": self.stand_s,
                "checked_frames": list(self.checked_frames)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ExitFeasibility:
        latest = d.get("latest_feasible_frame")
        return cls(feasible=bool(d["feasible"]), latest_feasible_frame=None if latest is None else int(latest),
                   tracker=str(d["tracker"]), transition_s=float(d["transition_s"]), stand_s=float(d["stand_s"]),
                   checked_frames=tuple(int(f) for f in d.get("checked_frames", ())))


@dataclass(frozen=True, kw_only=True)
class Boundary:
    """A half-open frame window [start, end) with candidate splice frames inside it."""

    window: tuple[int, int]
    candidates: tuple[int, ...]
    profile: BoundaryProfile
    feasibility: ExitFeasibility | None = None  # exits only, once a trackability check has run

    def to_dict(self) -> dict[str, Any]:
        out = {"window": list(self.window), "candidates": list(self.candidates), "profile": self.profile.to_dict()}
        if self.feasibility is not None:
            out["feasibility"] = self.feasibility.to_dict()
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Boundary:
        w = d["window"]
        feas = d.get("feasibility")
        return cls(window=(int(w[0]), int(w[1])), candidates=tuple(int(c) for c in d["candidates"]),
                   profile=BoundaryProfile.from_dict(d["profile"]),
                   feasibility=None if feas is None else ExitFeasibility.from_dict(feas))


@dataclass(frozen=True, kw_only=True)
class BoundaryPair:
    entry: Boundary
    exit: Boundary

    def to_dict(self) -> dict[str, Any]:
        return {"entry": self.entry.to_dict(), "exit": self.exit.to_dict()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BoundaryPair:
        return cls(entry=Boundary.from_dict(d["entry"]), exit=Boundary.from_dict(d["exit"]))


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
