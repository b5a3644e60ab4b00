"""What one execution produces: a record per control step and a summary per episode.

Loggers (MCAP, Rerun) consume these; they are plain arrays so that a logger never
needs the simulator. Angles in rad, positions in m, quaternions w,x,y,z, world frame
z up, time in seconds from the start of the episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skillmotion_io.core.records import JsonRecord
from skillmotion_runner.safety import SafetyMetrics


@dataclass(frozen=True, eq=False)
class StepRecord:
    """The state after one control step, and what produced it."""

    step: int
    time: float
    q: np.ndarray  # (J,) joint positions, in ``EpisodeHeader.joint_names`` order
    qd: np.ndarray  # (J,)
    target: np.ndarray  # (J,) PD position targets
    action: np.ndarray  # (J,) the policy's raw output (zeros for policy-free trackers)
    torque: np.ndarray  # (J,) applied joint torques, mean over the control step's physics steps
    root_pos: np.ndarray  # (3,)
    root_quat: np.ndarray  # (4,) w,x,y,z
    body_pos: np.ndarray  # (B, 3) world positions of ``EpisodeHeader.body_names``
    body_quat: np.ndarray  # (B, 4) w,x,y,z
    contacts: np.ndarray  # (2,) 1 where the left / right foot touches the floor
    ref_frame: int  # index of the reference frame at this time (30 Hz grid)
    segment: int  # index into ``EpisodeHeader.segments``
    ref_q: np.ndarray  # (J,) the reference joint positions at this time
    ref_root_pos: np.ndarray  # (3,)
    ref_root_quat: np.ndarray  # (4,)


@dataclass(frozen=True, kw_only=True)
class Segment(JsonRecord, coerce=False):
    """A part of the reference: an original skill, a seam or a bridge."""

    name: str
    kind: str  # "skill", "seam", "bridge", "exit" ...
    start_frame: int
    end_frame: int  # exclusive, reference frames


@dataclass(frozen=True, kw_only=True)
class EpisodeHeader(JsonRecord, coerce=False):
    """Known before the first step: who runs what."""

    asset: str
    tracker: str
    seed: int
    control_dt: float
    physics_dt: float
    joint_names: tuple[str, ...]
    body_names: tuple[str, ...]
    segments: tuple[Segment, ...]
    reference_fps: float
    reference_frames: int


@dataclass(frozen=True, kw_only=True)
class Event(JsonRecord, coerce=False):
    time: float
    kind: str  # "fall", "seam", "segment_start", "physics_failure", "end", "perturbation", "push"
    text: str


ENTRY_STEPS = 5  # control steps at a segment's start over which the jump into it is measured


@dataclass(frozen=True, kw_only=True)
class SegmentOutcome(JsonRecord, coerce=False):
    name: str
    kind: str
    completed: bool
    mean_joint_error: float | None
    start_s: float = 0.0  # reference time the segment starts
    end_s: float = 0.0  # reference time it ends (its last frame)
    reached: bool = True  # execution got to its first frame
    dq_max: float | None = None  # largest per-control-step joint jump of the executed robot inside it
    entry_dq: float | None = None  # the same over its first ENTRY_STEPS steps: the switch into it
    safety: SafetyMetrics | None = None  # hardware-safety measures over the segment (skillmotion_runner.safety)
    entry_safety: SafetyMetrics | None = None  # the same over its first ENTRY_STEPS steps


@dataclass(frozen=True, kw_only=True)
class EpisodeRecord(JsonRecord, coerce=False):
    """The result of one episode; ``to_dict`` is the ``--json`` record.

    Read back through ``from_dict``, a record written before a field existed takes its default.
    """

    asset: str
    tracker: str
    seed: int
    success: bool
    fall_time: float | None
    fall_cause: str | None
    duration_s: float  # simulated time
    reference_duration_s: float
    mean_joint_error: float
    max_joint_error: float
    root_drift_m: float  # planar distance between the robot's and the reference's root at the end
    torque_mean_abs: float
    torque_max_abs: float
    torque_saturation: float  # fraction of joint-steps at the effort limit
    seam_dq_max: float | None  # largest per-control-step jump of the executed joint targets at seams
    segments: tuple[SegmentOutcome, ...] = ()
    events: tuple[Event, ...] = ()
    wall_s: float = 0.0
    logs: dict[str, str] = field(default_factory=dict)
