"""Velocity-command schedules for command-driven policies, and the labels they imply.

A schedule is piecewise constant: (vx, vy, yaw rate) pieces with durations, in the
robot's heading frame (x forward, y left, yaw rate counter-clockwise), optionally
with a standing start and stop. The policy receives it through a
:class:`CommandReference`, so trackers that read their command from a reference
root (the holosoma LOCO tracker, declarative specs) run unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from skillmotion_io.core.errors import UsageError
from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_runner.reference import RefState

STAND_EPS = 0.05  # |command| (m/s, rad/s) below this is standing: the LOCO tracker's LOCO_STAND_EPS
TURN_RATE = 0.15  # rad/s of yaw-rate command above which a piece is a turn
SLOW_MPS = 0.35  # planar command below this is "slow"
FAST_MPS = 0.65  # ... at or above this "fast"
LABEL_MAX = 64  # the schema's limit for labels and aliases


def _unknown_command_keys(keys: list[str]) -> None:
    raise UsageError(f"unknown command keys {keys}", field="command_schedule")


@dataclass(frozen=True)
class Command(JsonRecord, coerce="read", unknown=_unknown_command_keys):
    """One piece of a schedule: a constant command held for ``duration_s``."""

    duration_s: float
    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0

    def __post_init__(self) -> None:
        values = (self.duration_s, self.vx, self.vy, self.yaw_rate)
        if not all(math.isfinite(v) for v in values) or self.duration_s <= 0:
            raise UsageError(f"command piece {values}: duration must be positive and values finite",
                             field="command_schedule")

    @property
    def vector(self) -> np.ndarray:
        return np.array([self.vx, self.vy, self.yaw_rate], dtype=np.float64)

    @property
    def moving(self) -> bool:
        return bool(np.abs(self.vector).max() > STAND_EPS)



STAND = Command(duration_s=1.0)


@dataclass(frozen=True)
class CommandSchedule(JsonRecord, order=("stand_start_s", "pieces"), coerce="read"):
    """Pieces of constant command; ``stand_start_s`` / ``stand_end_s`` add standing before and after."""

    pieces: tuple[Command, ...] = field(metadata=codec(key="commands", missing=()))
    stand_start_s: float = 0.0
    stand_end_s: float = 0.0

    def __post_init__(self) -> None:
        if not self.pieces and self.stand_start_s <= 0 and self.stand_end_s <= 0:
            raise UsageError("an empty command schedule", field="command_schedule")
        if self.stand_start_s < 0 or self.stand_end_s < 0:
            raise UsageError("standing start and stop must not be negative", field="command_schedule")

    @classmethod
    def of(cls, *pieces: Command, stand_start_s: float = 0.0, stand_end_s: float = 0.0) -> CommandSchedule:
        return cls(tuple(pieces), stand_start_s, stand_end_s)


    @property
    def timeline(self) -> tuple[Command, ...]:
        """Every piece in order, the standing start and stop included (what the policy is given)."""
        start = (Command(self.stand_start_s),) if self.stand_start_s > 0 else ()
        end = (Command(self.stand_end_s),) if self.stand_end_s > 0 else ()
        return (*start, *self.pieces, *end)

    def to_list(self) -> list[dict[str, float]]:
        """The timeline as provenance records it: [{start_s, duration_s, vx, vy, yaw_rate}, ...]."""
        out, t = [], 0.0
        for p in self.timeline:
            out.append({"start_s": round(t, 9), **p.to_dict()})
            t += p.duration_s
        return out

    @property
    def duration_s(self) -> float:
        return float(sum(p.duration_s for p in self.timeline))

    def at(self, t: float) -> np.ndarray:
        """The command (vx, vy, yaw rate) at time ``t``; standing before 0, the last piece after the end."""
        if t < 0:
            return np.zeros(3)
        end = 0.0
        timeline = self.timeline
        for p in timeline:
            end += p.duration_s
            if t < end - 1e-9:
                return p.vector
        return timeline[-1].vector

    def moving_windows(self) -> list[tuple[float, float, Command]]:
        """(start, end, piece) of every moving piece."""
        out, t = [], 0.0
        for p in self.timeline:
            if p.moving:
                out.append((t, t + p.duration_s, p))
            t += p.duration_s
        return out


def kind_of(piece: Command) -> str:
    """stand, forward, backward, sideways, diagonal, turn_in_place or turn_while_walking."""
    planar = math.hypot(piece.vx, piece.vy)
    turning = abs(piece.yaw_rate) >= TURN_RATE  # a small yaw rate while walking is steering, not turning
    if planar <= STAND_EPS:
        return "turn_in_place" if piece.moving else "stand"
    if turning:
        return "turn_while_walking"
    angle = math.degrees(math.atan2(piece.vy, piece.vx))
    if abs(angle) <= 22.5:
        return "forward"
    if abs(angle) >= 157.5:
        return "backward"
    if 67.5 <= abs(angle) <= 112.5:
        return "sideways"
    return "diagonal"


def _speed_word(v: float) -> str:
    return "slow" if v < SLOW_MPS else "fast" if v >= FAST_MPS else ""


def _piece_words(piece: Command) -> tuple[str, list[str]]:
    """The label of one moving piece and its aliases."""
    kind = kind_of(piece)
    side = "left" if piece.yaw_rate > 0 else "right"
    planar = math.hypot(piece.vx, piece.vy)
    if kind == "turn_in_place":
        return f"turn {side}", [f"turn in place {side}", f"turn on the spot {side}", f"rotate {side}", "turn"]
    if kind == "turn_while_walking":
        way = "walking" if piece.vx >= 0 else "walking backward"
        return f"turn {side} while {way}", [f"walk and turn {side}", f"curve {side}", "turn while walking", "walk"]
    if kind == "forward" or kind == "backward":
        direction = kind
        speed = _speed_word(planar)
        label = f"walk {direction}" + (f" {speed}" if speed else "")
        aliases = [f"walk {direction}", "walk" if direction == "forward" else "walk back"]
        if speed:
            aliases += [f"{speed} walk {direction}", f"walk {direction} {'slowly' if speed == 'slow' else 'quickly'}"]
        return label, aliases
    if kind == "sideways":
        side = "left" if piece.vy > 0 else "right"
        return f"side step {side}", [f"sidestep {side}", f"walk sideways {side}", f"strafe {side}", "side step"]
    fwd = "forward" if piece.vx > 0 else "backward"
    side = "left" if piece.vy > 0 else "right"
    return f"walk diagonally {fwd} {side}", [f"walk {fwd} {side}", "walk diagonally", "walk"]


def describe(schedule: CommandSchedule) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
    """A label, aliases and tags from the commands (e.g. ``walk forward slow``; ``stand``).

    Several different moving pieces are joined with "into" (not "then" or "and": a
    planner reads those as sequencing words, and one rollout is one skill). A standing start and stop
    add the aliases "... from standing" and tags ``starts_standing`` / ``ends_standing``,
    which tell the composer the clip may be entered and left at rest. A standing pause
    between moving pieces (stop-and-go) leaves the label as it is (the pause is not a skill
    of its own) and adds the tag ``stops_midway`` and the alias "stop and go".
    """
    moving = [p for p in schedule.timeline if p.moving]
    if not moving:
        return "stand", ("stand still", "standing", "idle"), ("stand",)
    parts: list[str] = []
    aliases: list[str] = []
    for p in moving:
        label, extra = _piece_words(p)
        if not parts or parts[-1] != label:
            parts.append(label)
        aliases += [label, *extra]
    label = " into ".join(parts)
    if len(label) > LABEL_MAX:
        label = parts[0]
    tags = sorted({kind_of(p) for p in moving})
    if schedule.stand_start_s > 0:
        tags.append("starts_standing")
    if schedule.stand_end_s > 0:
        tags.append("ends_standing")
    if schedule.stand_start_s > 0 and schedule.stand_end_s > 0:
        aliases += [f"{parts[0]} from standing", "start and stop"]
    moving_at = [i for i, p in enumerate(schedule.pieces) if p.moving]  # not empty: ``moving`` is not
    if any(not p.moving for p in schedule.pieces[moving_at[0]:moving_at[-1]]):
        tags.append("stops_midway")
        aliases.append("stop and go")
    aliases = [a for a in dict.fromkeys(aliases) if a != label and len(a) <= LABEL_MAX]
    return label, tuple(aliases), tuple(tags)


class CommandReference:
    """A reference that carries a command schedule to a tracker, for trackers that read commands from a root.

    It stands at the origin facing +x in the policy's default pose, with its root velocity
    and yaw rate equal to the command. So the holosoma LOCO tracker's ``command(t)``
    (reference root velocity in its heading frame) returns exactly the scheduled command,
    and declarative specs see it through ``ref_root_lin_vel_local_xy`` (vx, vy) and
    ``ref_yaw_rate_local`` (yaw rate). Pose terms see the default standing pose, and
    ``ref_root_height`` the standing height. ``offset_s`` delays the schedule (the policy
    stands before it starts).
    """

    def __init__(self, schedule: CommandSchedule, default_pose: np.ndarray, standing_height_m: float,
                 name: str = "command schedule", offset_s: float = 0.0) -> None:
        self.schedule = schedule
        self.default_pose = np.asarray(default_pose, dtype=np.float64)
        self.standing_height_m = float(standing_height_m)
        self.name = name
        self.offset_s = offset_s

    @property
    def duration_s(self) -> float:
        return self.offset_s + self.schedule.duration_s

    def command(self, t: float) -> np.ndarray:
        return self.schedule.at(t - self.offset_s)

    def at(self, t: float) -> RefState:
        c = self.command(t)
        return RefState(joint_pos=self.default_pose.copy(), joint_vel=np.zeros_like(self.default_pose),
                        root_pos=np.array([0.0, 0.0, self.standing_height_m]), root_quat=np.array([1.0, 0.0, 0.0, 0.0]),
                        root_lin_vel=np.array([c[0], c[1], 0.0]), root_ang_vel=np.array([0.0, 0.0, c[2]]), frame=0)
