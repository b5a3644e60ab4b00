"""Where a supervised episode stands: the robot's measured state, the plan's progress, and the phases
of its one record.

After a recovery the rest of the plan starts from the robot as measured (:class:`MeasuredState`), and
a ``Replanner`` (implemented by the application layer with the composer) composes it. The plan's
progress across replans (:class:`PlanProgress`) retries an interrupted skill once, then skips it.

A supervised episode (``skillmotion_runner.recovery.supervise``) runs one MjData on one clock, but its
reference changes: a replan starts a composed remainder, a hand-back resumes the interrupted reference
after the recovery's pause. Each is a :class:`Phase` with its own ``EpisodeMetrics`` on a
reference delayed onto the episode's clock (:class:`Delayed`); :func:`combine` sums them into
the episode's record and :func:`plan_completed` scores the original plan by plan index.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any, Protocol, cast

import mujoco
import numpy as np

from skillmotion_runner.episode_metrics import EpisodeMetrics
from skillmotion_runner.g1_constants import JOINT_NAMES
from skillmotion_runner.logs.base import EpisodeLogger
from skillmotion_runner.records import EpisodeHeader, EpisodeRecord, Event, SegmentOutcome, StepRecord
from skillmotion_runner.reference import Reference, RefState
from skillmotion_runner.routing import RoutedTracker
from skillmotion_runner.scene import Scene
from skillmotion_runner.stepping import Episode, proprio_of
from skillmotion_runner.trackers.base import Proprio, Tracker


@dataclass(frozen=True, eq=False)
class MeasuredState:
    """The robot's state where the remainder of a plan starts (runner joint order, world frame)."""

    joint_pos: np.ndarray  # (J,)
    joint_vel: np.ndarray  # (J,)
    root_pos: np.ndarray  # (3,)
    root_quat: np.ndarray  # (4,) w,x,y,z
    root_lin_vel: np.ndarray  # (3,) world
    root_ang_vel: np.ndarray  # (3,) world
    joint_names: tuple[str, ...] = JOINT_NAMES

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(map(float, v)) if isinstance(v, np.ndarray) else list(v)) for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> MeasuredState:
        arrays = {k: np.asarray(doc[k], dtype=np.float64) for k in
                  ("joint_pos", "joint_vel", "root_pos", "root_quat", "root_lin_vel", "root_ang_vel")}
        return cls(**arrays, joint_names=tuple(doc.get("joint_names", JOINT_NAMES)))


def measured_state(scene: Scene, data: mujoco.MjData) -> MeasuredState:
    """The state of ``data`` as the replanner takes it (what the tracker observes, angular velocity in the world)."""
    p = proprio_of(scene, data)
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, p.root_quat)
    return MeasuredState(joint_pos=p.q, joint_vel=p.qd, root_pos=p.root_pos, root_quat=p.root_quat,
                         root_lin_vel=p.root_lin_vel, root_ang_vel=rot.reshape(3, 3) @ p.root_ang_vel_body)


class Replanner(Protocol):
    """Composes the rest of a plan from a measured state (implemented by the application layer)."""

    def replan(self, remaining: Sequence[str], state: MeasuredState, *, name: str = "replanned",
               avoid: Sequence[str] = ()) -> Reference:
        """A reference whose first frame is ``state``'s pose and whose skills are ``remaining``, in order; the
        assets in ``avoid`` (the one the robot fell in) are not used where a label has another."""
        ...


def skill_segments(reference: Reference) -> list[int]:
    """Indices of ``reference``'s skill segments, in order."""
    return [i for i, s in enumerate(reference.segments) if s.kind == "skill"]


def interrupted_asset(reference: Reference, t: float) -> str | None:
    """The asset id of the skill segment running at ``t`` of ``reference`` (in a transition: the next
    skill's), or None when the reference does not say."""
    k, skills = current_skill(reference, t), skill_segments(reference)
    ids = getattr(reference, "asset_ids", ())
    return ids[skills[k]] if k < len(skills) and skills[k] < len(ids) else None


def current_skill(reference: Reference, t: float) -> int:
    """Index among ``reference``'s skill segments of the one running at ``t`` (in a transition: the next one;
    past the last: their count)."""
    frame = min(int(t * reference.fps + 1e-9), reference.num_frames - 1)
    skills = skill_segments(reference)
    for k, i in enumerate(skills):
        if frame < reference.segments[i].end_frame:
            return k
    return len(skills)


class PlanProgress:
    """Where an episode is in its plan across replans: the interrupted skill is retried once, then skipped."""

    def __init__(self, plan: Sequence[str]) -> None:
        self.plan = list(plan)
        self.offset = 0  # plan index of the current reference's first skill
        self.retried: set[int] = set()

    def exhausted(self, reference: Reference, t: float) -> bool:
        """Whether the skill running at ``t`` of ``reference`` (the current one) has had its retry."""
        return self.offset + current_skill(reference, t) in self.retried

    def remaining(self, reference: Reference, t: float) -> list[str]:
        """The plan left after an interruption at ``t`` of ``reference`` (the current one): from the
        interrupted skill when it has not been retried yet, else from the one after it."""
        i = self.offset + current_skill(reference, t)
        if i in self.retried:
            i += 1
        else:
            self.retried.add(i)
        self.offset = i
        return self.plan[i:]


@dataclass(frozen=True)
class RecoveryStatus:
    """After a recovery step: ``running``, ``stable`` (held long enough) or ``failed`` (timeout or fall)."""

    state: str
    time: float  # episode time
    elapsed_s: float  # since the takeover
    stable_s: float  # how long the stability condition has held
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class Delayed:
    """A replanned reference on the episode's clock: ``at(t)`` is ``base.at(t - t0)`` (frames are base's)."""

    def __init__(self, base: Reference, t0: float) -> None:
        self.base, self.t0 = base, t0

    @property
    def duration_s(self) -> float:
        return self.t0 + self.base.duration_s

    def at(self, t: float) -> RefState:
        return self.base.at(t - self.t0)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.base, name)


class Offset(Tracker):
    """A tracker reset on a replanned (or resumed) reference, asked for actions on the episode's clock."""

    def __init__(self, inner: Tracker, t0: float) -> None:
        self.inner, self.t0, self.spec = inner, t0, inner.spec

    def reset(self, reference: Reference, proprio: Proprio) -> None:
        self.inner.reset(reference, proprio)

    def act(self, t: float, proprio: Proprio) -> tuple[np.ndarray, np.ndarray]:
        out = self.inner.act(t - self.t0, proprio)
        self.spec = self.inner.spec  # a routed inner tracker's changes at its switches
        return out


class PhaseLoggers:
    """The loggers as one phase's metrics sees them: the header only from the first phase, segment
    indices shifted into the combined segment table, and ``close`` left to the supervisor."""

    def __init__(self, loggers: tuple[EpisodeLogger, ...], *, first: bool, segment_offset: int) -> None:
        self.loggers, self.first, self.offset = loggers, first, segment_offset

    def open(self, header: EpisodeHeader) -> None:
        if self.first:
            for log in self.loggers:
                log.open(header)

    def step(self, record: StepRecord) -> None:
        rec = replace(record, segment=record.segment + self.offset) if self.offset else record
        for log in self.loggers:
            log.step(rec)

    def event(self, ev: Event) -> None:
        for log in self.loggers:
            log.event(ev)

    def close(self, record: EpisodeRecord) -> None:
        pass


def phase_loggers(loggers: tuple[EpisodeLogger, ...], *, first: bool, segment_offset: int
                   ) -> tuple[EpisodeLogger, ...]:
    return (cast(Any, PhaseLoggers(loggers, first=first, segment_offset=segment_offset)),) if loggers else ()


@dataclass
class Phase:
    reference: Reference
    t0: float  # episode time of the reference's time 0
    plan_offset: int  # plan index of the reference's first skill
    metrics: EpisodeMetrics
    segment_offset: int
    cut_s: float | None = None  # episode time it was interrupted at
    resume_s: float | None = None  # a hand-back's: reference time it resumed at (what ended before was the
    #                                 previous phase's)


def n_segments(phases: list[Phase]) -> int:
    return sum(len(p.reference.segments) for p in phases)


def plan_completed(phases: list[Phase], record: EpisodeRecord, n_plan: int) -> list[bool]:
    """Per plan index: whether some phase completed that skill (a phase's k-th skill is plan index offset + k)."""
    done = [False] * n_plan
    outcomes = [s for s in record.segments if s.kind != "recovery"]
    i = 0
    for p in phases:
        k = 0
        for s in p.reference.segments:
            out = outcomes[i]
            i += 1
            if s.kind != "skill":
                continue
            if p.plan_offset + k < n_plan and out.completed:
                done[p.plan_offset + k] = True
            k += 1
    return done


def combine(ep: Episode, phases: list[Phase], extra: list[tuple[int, SegmentOutcome]], tracker: Tracker,
             started: float, plan: list[str], by_plan: bool) -> EpisodeRecord:
    """The episode's record over its phases: what ``EpisodeMetrics.finish`` computes for one, summed."""
    end_t = ep.k * ep.dt
    fall, failure = ep.fall, ep.failure
    fail_t = fall[0] if fall else (end_t if failure else None)
    segments: list[SegmentOutcome] = []
    for i, p in enumerate(phases):
        cut = p.cut_s if p.cut_s is not None else fail_t
        shift = lambda s, t0=p.t0: replace(s, start_s=s.start_s + t0, end_s=s.end_s + t0)  # noqa: E731
        outcomes = p.metrics.outcomes(None if cut is None else cut - p.t0)
        if p.resume_s is not None:  # a resumed reference: what ended before the pause was the previous phase's
            outcomes = tuple(s if s.end_s >= p.resume_s else replace(s, completed=False, reached=False)
                             for s in outcomes)
        segments += [shift(s) for s in outcomes]
        segments += [s for j, s in extra if j == i]
    ms = [p.metrics for p in phases]
    errors = np.array([e for m in ms for e in m.errors])
    n = max(len(errors), 1)
    last = phases[-1]
    final_ref = last.reference.at(end_t)
    seam = [m.seam_dq for m in ms if m.seam_dq is not None]
    first = phases[0].metrics.reference
    record = EpisodeRecord(
        asset=first.name, tracker=tracker.spec.name if not isinstance(tracker, RoutedTracker) else tracker.initial,
        seed=ep.config.seed, success=fall is None and failure is None, fall_time=fail_t,
        fall_cause=fall[1] if fall else failure, duration_s=end_t,
        reference_duration_s=last.reference.duration_s if len(phases) > 1 else first.duration_s,
        mean_joint_error=float(errors.mean()) if errors.size else float("nan"),
        max_joint_error=float(errors.max()) if errors.size else float("nan"),
        root_drift_m=float(np.linalg.norm(ep.proprio.root_pos[:2] - final_ref.root_pos[:2])),
        torque_mean_abs=sum(m.torque_abs_sum for m in ms) / n, torque_max_abs=max(m.torque_abs_max for m in ms),
        torque_saturation=sum(m.saturated for m in ms) / n, seam_dq_max=max(seam) if seam else None,
        segments=tuple(segments), events=tuple(ev for m in ms for ev in m.events),
        wall_s=time.perf_counter() - started)
    if by_plan and record.success and not all(plan_completed(phases, record, len(plan))):
        missed = [plan[i] for i, ok in enumerate(plan_completed(phases, record, len(plan))) if not ok]
        record = replace(record, success=False, fall_time=end_t,
                         fall_cause=f"planned skills not completed after replanning: {', '.join(missed)}")
    return record
