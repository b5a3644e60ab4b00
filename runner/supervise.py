"""Supervised episodes: routed trackers and recovery from predicted falls, in one episode record.

The stepping core (``runner.stepping.Episode``) runs one reference with one tracker. A
supervisor drives one such episode and, between its control steps:

* hands over between trackers at a routed composition's switches (``runner.routing``), each
  switch an event;
* with a :class:`RecoveryPolicy`, runs a ``FallPredictor`` after every step; on a prediction it
  emits ``fall_predicted``, the ``RecoveryController`` takes over (``recovery_takeover``), and
  once the robot is stable (``recovery_stable``) the ``Replanner`` it was handed composes the
  rest of the plan from the measured state (``replan``); the episode goes on with the same
  MjData, perturbation draw, step counter and loggers, on the replanned reference, so times
  continue and there is one MCAP and one Rerun recording. The interrupted skill is retried once
  (``runner.recovery.PlanProgress``). A recovery that fails (timeout, fall) ends the episode as a
  failure with its reason.

The record is the stepping core's, put together over the phases (before and after each replan;
segment times on the episode's clock, a ``recovery`` segment for each takeover). With recovery
the success rule is unchanged in meaning: every planned skill of the original plan completes
(counted by plan index across replans, never from a replanned reference's segments) and the
episode neither falls nor fails. After a replan the tracker in control at the takeover follows the
replanned reference alone (a replan names no routing). During a recovery the perturbation's pushes
continue on schedule; observation noise and action delay do not apply to LOCO.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any, cast

import numpy as np

from runner.execute import EpisodeConfig, advance
from runner.fall_predict import DEFAULT_PREDICTOR, FallPredictor, PredictorConfig, measure
from runner.falls import FallDetector
from runner.logs.base import EpisodeLogger
from runner.metrics import EpisodeMetrics
from runner.records import EpisodeHeader, EpisodeRecord, Event, SegmentOutcome, StepRecord
from runner.recovery import (
    DEFAULT_RECOVERY,
    PlanProgress,
    RecoveryConfig,
    RecoveryController,
    RecoveryStatus,
    Replanner,
)
from runner.reference import Reference, RefState
from runner.routing import RoutedTracker, private_scene
from runner.stepping import Episode, episode_steps
from runner.trackers.base import Proprio, Tracker

REPLANNER_GROUP = "skillmotion.replanners"  # entry points: name -> factory(library path) -> Replanner
EVENT_KINDS = ("fall_predicted", "recovery_takeover", "recovery_stable", "recovery_failed", "replan")


@dataclass(frozen=True, kw_only=True)
class RecoveryPolicy:
    """How a supervised episode watches for falls and recovers (``to_dict``/``from_dict`` for records)."""

    predictor: PredictorConfig = DEFAULT_PREDICTOR
    recovery: RecoveryConfig = DEFAULT_RECOVERY

    def to_dict(self) -> dict[str, Any]:
        return {"predictor": self.predictor.to_dict(), "recovery": self.recovery.to_dict()}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> RecoveryPolicy:
        unknown = sorted(set(doc) - {"predictor", "recovery"})
        if unknown:
            raise ValueError(f"recovery policy: unknown field {unknown[0]!r}")
        return cls(predictor=PredictorConfig.from_dict(doc.get("predictor", {})),
                   recovery=RecoveryConfig.from_dict(doc.get("recovery", {})))


DEFAULT_POLICY = RecoveryPolicy()
DEFAULT_CONFIG = EpisodeConfig()


def load_replanner(library: str, name: str = "library") -> Replanner:
    """The replanner registered as ``name`` in the ``skillmotion.replanners`` entry points, built on
    ``library`` (the runner does not import the composer: the application layer registers it)."""
    from importlib.metadata import entry_points
    from pathlib import Path

    from skillmotion_io.errors import UsageError

    found = [ep for ep in entry_points(group=REPLANNER_GROUP) if ep.name == name]
    if not found:
        raise UsageError(f"no replanner {name!r} is installed (entry-point group {REPLANNER_GROUP})", field="recover")
    return cast(Replanner, found[0].load()(Path(library)))


class _Delayed:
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


class _Offset(Tracker):
    """A tracker reset on a replanned reference, asked for actions on the episode's clock."""

    def __init__(self, inner: Tracker, t0: float) -> None:
        self.inner, self.t0, self.spec = inner, t0, inner.spec

    def reset(self, reference: Reference, proprio: Proprio) -> None:
        self.inner.reset(reference, proprio)

    def act(self, t: float, proprio: Proprio) -> tuple[np.ndarray, np.ndarray]:
        return self.inner.act(t - self.t0, proprio)


class _PhaseLoggers:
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


def _phase_loggers(loggers: tuple[EpisodeLogger, ...], *, first: bool, segment_offset: int
                   ) -> tuple[EpisodeLogger, ...]:
    return (cast(Any, _PhaseLoggers(loggers, first=first, segment_offset=segment_offset)),) if loggers else ()


@dataclass
class _Phase:
    reference: Reference
    t0: float  # episode time of the reference's time 0
    plan_offset: int  # plan index of the reference's first skill
    metrics: EpisodeMetrics
    segment_offset: int
    cut_s: float | None = None  # episode time it was interrupted at


@dataclass(frozen=True, kw_only=True)
class Supervised:
    """A supervised episode's record and what the supervisor adds to it (routing, recovery)."""

    record: EpisodeRecord
    routing: dict[str, Any] | None = None
    recovery: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        out = self.record.to_dict()
        if self.routing is not None:
            out["routing"] = self.routing
        if self.recovery is not None:
            out["recovery"] = self.recovery
        return out


@dataclass
class _Counts:
    predictions: int = 0
    takeovers: int = 0
    caught: int = 0
    failed: int = 0
    replans: int = 0
    recoveries: list[dict[str, Any]] = field(default_factory=list)


def run_supervised(reference: Reference, tracker: Tracker, config: EpisodeConfig = DEFAULT_CONFIG,
                   loggers: tuple[EpisodeLogger, ...] = (), *, policy: RecoveryPolicy | None = None,
                   replanner: Replanner | None = None, plan: Sequence[str] | None = None,
                   recovery_tracker: Tracker | None = None) -> Supervised:
    """One episode of ``reference``: routed when ``tracker`` is a ``RoutedTracker``, watched and recovered
    when ``policy`` is given (``replanner`` composes the rest of ``plan``, the skill labels in order;
    default: the reference's skill segment names)."""
    routed = tracker if isinstance(tracker, RoutedTracker) else None
    scene = private_scene(tracker.spec) if (routed is not None or policy is not None) else None
    plan = list(plan) if plan is not None else [s.name for s in reference.segments if s.kind == "skill"]
    started = time.perf_counter()
    metrics = EpisodeMetrics(reference, _phase_loggers(loggers, first=True, segment_offset=0))
    ep = Episode(reference, tracker.spec, config, observer=metrics, scene=scene)
    metrics.open(ep)
    tracker.reset(reference, ep.observation)
    phases = [_Phase(reference, 0.0, 0, metrics, 0)]
    predictor = FallPredictor(ep.scene, ep.dt, policy.predictor) if policy is not None else None
    controller = RecoveryController(recovery_tracker, policy.recovery) if policy is not None else None
    progress, counts = PlanProgress(plan), _Counts()
    extra_segments: list[tuple[int, SegmentOutcome]] = []  # (phase index it follows, recovery segment)
    driver: Tracker = tracker
    while not ep.done:
        if routed is not None and driver is routed:
            ev = routed.on_switch(ep.k, ep.observation, ep.model, ep.perturb.motor_factor)
            if ev is not None:
                ep.spec = routed.spec  # the incoming tracker's decimation
                ep.emit(ev)
        advance(ep, driver)
        if predictor is None or ep.done:
            continue
        feet = ep.contacts.classify(ep.data)[0]
        low = None if ep.ref_low_z is None else partial(ep.ref_low_z, ep.ref.frame)
        pred = predictor.update(ep.t, measure(ep.model, ep.data, feet), ep.ref, low)
        if pred is None:
            continue
        assert controller is not None and policy is not None
        counts.predictions += 1
        ep.emit(Event(time=ep.t, kind="fall_predicted", text=f"{pred.cause} (since {pred.time:.2f} s)"))
        phase = phases[-1]
        phase.cut_s = t_take = ep.t
        in_control = routed.trackers[routed.active] if (routed is not None and driver is routed) else \
            (driver.inner if isinstance(driver, _Offset) else driver)
        status = _recover(ep, controller, loggers, _n_segments(phases) + len(extra_segments), counts)
        extra_segments.append((len(phases) - 1, SegmentOutcome(
            name=f"recovery ({controller.tracker.spec.name})", kind="recovery", completed=status.state == "stable",
            mean_joint_error=None, start_s=t_take, end_s=ep.t, reached=True)))
        counts.recoveries.append({"predicted": pred.to_dict(), "takeover_s": t_take, **status.to_dict()})
        if status.state != "stable":
            counts.failed += 1
            ep.emit(Event(time=ep.t, kind="recovery_failed", text=status.reason))
            ep.failure, ep.done = f"recovery failed: {status.reason}", True
            break
        counts.caught += 1
        state = controller.hand_back()
        ep.emit(Event(time=ep.t, kind="recovery_stable",
                      text=f"stable for {status.stable_s:.2f} s after {status.elapsed_s:.2f} s; {in_control.spec.name} "
                           "back in control"))
        remaining = progress.remaining(phase.reference, t_take - phase.t0)
        if not remaining:
            ep.done = True  # nothing of the plan left: the episode ends where the recovery left it
            break
        if replanner is None:
            ep.failure, ep.done = "fall predicted and caught, but no replanner was given to resume the plan", True
            break
        try:
            replanned = replanner.replan(remaining, state, name=f"{reference.name} (replan {counts.replans + 1})")
        except Exception as exc:  # a remainder the composer cannot build ends the episode with its reason
            ep.failure, ep.done = f"replan failed: {getattr(exc, 'message', exc)}", True
            break
        counts.replans += 1
        ep.emit(Event(time=ep.t, kind="replan", text=f"from the measured state: {', '.join(remaining)} ("
                      + ", ".join(f"{s.kind} {s.name}" for s in replanned.segments) + ")"))
        seg_offset = _n_segments(phases) + len(extra_segments)
        delayed = cast(Reference, _Delayed(replanned, ep.t))
        metrics = EpisodeMetrics(delayed, _phase_loggers(loggers, first=False, segment_offset=seg_offset))
        phases.append(_Phase(delayed, ep.t, progress.offset, metrics, seg_offset))
        driver = _rebind(ep, delayed, replanned, metrics, in_control)
        predictor.reset()
    record = _combine(ep, phases, extra_segments, tracker, started, plan, policy is not None)
    for log in loggers:
        log.close(record)
    routing = _routing(routed, reference, ep.dt) if routed is not None else None
    recovery = None
    if policy is not None:
        done = _plan_completed(phases, record, len(plan))
        recovery = {"predictions": counts.predictions, "takeovers": counts.takeovers, "caught": counts.caught,
                    "failed": counts.failed, "replans": counts.replans, "plan": plan, "plan_completed": done,
                    "recoveries": counts.recoveries, "policy": policy.to_dict()}
    return Supervised(record=record, routing=routing, recovery=recovery)


def _n_segments(phases: list[_Phase]) -> int:
    return sum(len(p.reference.segments) for p in phases)


def _recover(ep: Episode, controller: RecoveryController, loggers: tuple[EpisodeLogger, ...], segment: int,
             counts: _Counts) -> RecoveryStatus:
    """LOCO in control from now until stable or failed; the perturbation's pushes go on; steps logged."""
    t_take, k0 = ep.t, ep.k
    controller.takeover(ep.scene, ep.data, t_take, ep.spec, ep.perturb.motor_factor)
    counts.takeovers += 1
    ep.emit(Event(time=t_take, kind="recovery_takeover", text=f"{controller.tracker.spec.name} takes over from "
                  f"{ep.spec.name}"))
    hold_q, hold_pos, hold_quat = ep.proprio.q, ep.proprio.root_pos, ep.proprio.root_quat
    step = k0
    while True:
        for ev in ep.perturb.before_physics(ep.data, step):  # perturbation hook: pushes on schedule
            ep.emit(ev)
        status = controller.step()
        step += 1
        if loggers:
            d = ep.data
            rec = StepRecord(step=step - 1, time=step * ep.dt, q=d.qpos[ep.scene.joint_qpos].copy(),
                             qd=d.qvel[ep.scene.joint_dof].copy(), target=d.ctrl.copy(), action=np.zeros(d.ctrl.shape),
                             torque=d.actuator_force.copy(), root_pos=d.qpos[0:3].copy(), root_quat=d.qpos[3:7].copy(),
                             body_pos=d.xpos[1:].copy(), body_quat=d.xquat[1:].copy(),
                             contacts=ep.contacts.classify(d)[0], ref_frame=ep.ref.frame, segment=segment,
                             ref_q=hold_q, ref_root_pos=hold_pos, ref_root_quat=hold_quat)
            for log in loggers:
                log.step(rec)
        if status.state != "running":
            break
    ep.k = step  # the episode's clock continues past the recovery
    return status


def _rebind(ep: Episode, delayed: Reference, replanned: Reference, metrics: EpisodeMetrics,
            in_control: Tracker) -> Tracker:
    """The episode goes on with the replanned reference from its current state and step count."""
    ep.reference, ep.ref_low_z = delayed, replanned.lowest_z
    ep.n_steps = episode_steps(delayed, ep.dt, ep.config.extra_time_s)
    ep.falls = FallDetector(control_dt=ep.dt)
    ep.fall, ep.ref, ep.observer = None, delayed.at(ep.t), metrics
    ep.spec = in_control.spec
    ep.done = ep.k >= ep.n_steps
    metrics.open(ep)
    driver = _Offset(in_control, ep.t)
    driver.reset(replanned, ep.observation)
    return driver


def _plan_completed(phases: list[_Phase], record: EpisodeRecord, n_plan: int) -> list[bool]:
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


def _combine(ep: Episode, phases: list[_Phase], extra: list[tuple[int, SegmentOutcome]], tracker: Tracker,
             started: float, plan: list[str], by_plan: bool) -> EpisodeRecord:
    """The episode's record over its phases: what ``EpisodeMetrics.finish`` computes for one, summed."""
    end_t = ep.k * ep.dt
    fall, failure = ep.fall, ep.failure
    fail_t = fall[0] if fall else (end_t if failure else None)
    segments: list[SegmentOutcome] = []
    for i, p in enumerate(phases):
        cut = p.cut_s if p.cut_s is not None else fail_t
        shift = lambda s, t0=p.t0: replace(s, start_s=s.start_s + t0, end_s=s.end_s + t0)  # noqa: E731
        segments += [shift(s) for s in p.metrics.outcomes(None if cut is None else cut - p.t0)]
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
    if by_plan and record.success and not all(_plan_completed(phases, record, len(plan))):
        missed = [plan[i] for i, ok in enumerate(_plan_completed(phases, record, len(plan))) if not ok]
        record = replace(record, success=False, fall_time=end_t,
                         fall_cause=f"planned skills not completed after replanning: {', '.join(missed)}")
    return record


def _routing(routed: RoutedTracker, reference: Reference, dt: float) -> dict[str, Any]:
    """Which tracker the table names for each segment, which ran in it (a hand-over inside a transition:
    both), and the switches."""
    ran = []
    for s in reference.segments:
        first, last = int(np.ceil(s.start_frame / reference.fps / dt - 1e-9)), int((s.end_frame - 1) / reference.fps / dt)
        ran.append(sorted({routed.spec_at(k).name for k in range(first, max(first, last) + 1)}))
    return {"segment_trackers": list(routed.per_segment), "ran": ran,
            "switches": [sw.to_dict() for sw in routed.schedule]}
