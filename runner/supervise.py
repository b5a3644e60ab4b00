"""Supervised episodes: routed trackers and recovery from predicted falls, in one episode record.

The stepping core (``skillmotion_runner.stepping.Episode``) runs one reference with one tracker. A
supervisor drives one such episode and, between its control steps:

* hands over between trackers at a routed composition's switches (``skillmotion_runner.routing``), each
  switch an event;
* with a :class:`RecoveryPolicy`, runs a ``FallPredictor`` after every step; on a prediction it
  emits ``fall_predicted``; once the policy's ``ConfirmRule`` confirms it (by default at once: the
  lead decides what can be caught), and where the policy asks for it a look-ahead on the nominal model
  shows the tracker falling (``skillmotion_runner.lookahead``; else ``fall_dismissed``), the recovery controller
  takes over (``recovery_takeover``; by default the tracker in control settles to a stand,
  ``skillmotion_runner.settle``; or holosoma LOCO, ``skillmotion_runner.recovery``), and once the robot is stable (``recovery_stable``) either, when it
  stands within ``handback_max_error_rad`` (mean joint error) of the interrupted reference, the
  tracker resumes that reference where it was left, after the recovery's pause
  (``recovery_handback``, no replan), or the ``Replanner`` it was handed composes the
  rest of the plan from the measured state (``replan``); the episode goes on with the same
  MjData, perturbation draw, step counter and loggers, on the replanned reference, so times
  continue and there is one MCAP and one Rerun recording. The interrupted skill is retried once
  (``skillmotion_runner.recovery.PlanProgress``), played by another asset of its label where the library has
  one (the replanner is told to avoid the asset the robot fell in). A prediction in a skill that has
  had its retry takes nothing over: a second interruption could only skip the skill and so fail the
  plan, while the tracker may yet get through. A recovery that fails (timeout, fall) ends the
  episode as a failure with its reason.

The record is the stepping core's, put together over the phases (before and after each replan;
segment times on the episode's clock, a ``recovery`` segment for each takeover). With recovery
the success rule is unchanged in meaning: every planned skill of the original plan completes
(counted by plan index across replans, never from a replanned reference's segments) and the
episode neither falls nor fails. After a replan the tracker in control at the takeover follows the
replanned reference alone; a routed episode routes the replanned reference anew, each remaining skill
with the tracker the original table gives its plan index (``RoutedTracker.for_remainder``). During a recovery the perturbation's pushes
continue on schedule; observation noise and action delay do not apply to LOCO.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any, cast

import numpy as np

from skillmotion_runner.episode_metrics import EpisodeMetrics
from skillmotion_runner.execute import EpisodeConfig, advance
from skillmotion_runner.fall_predict import (
    DEFAULT_CONFIRM,
    DEFAULT_PREDICTOR,
    PREDICTOR_ONLY,
    Confirmation,
    ConfirmRule,
    FallPredictor,
    Prediction,
    PredictorConfig,
    measure,
)
from skillmotion_runner.falls import FallDetector
from skillmotion_runner.logs.base import EpisodeLogger
from skillmotion_runner.lookahead import NO_LOOKAHEAD, LookaheadConfig, look_ahead
from skillmotion_runner.phases import (
    Delayed,
    Offset,
    Phase,
    combine,
    n_segments,
    phase_loggers,
    plan_completed,
)
from skillmotion_runner.records import EpisodeRecord, Event, SegmentOutcome, StepRecord
from skillmotion_runner.recovery import (
    DEFAULT_RECOVERY,
    MeasuredState,
    PlanProgress,
    RecoveryConfig,
    RecoveryController,
    RecoveryStatus,
    Replanner,
    interrupted_asset,
)
from skillmotion_runner.reference import Reference
from skillmotion_runner.routing import RoutedTracker, ShiftedReference, apply_spec, private_scene
from skillmotion_runner.scene import Scene
from skillmotion_runner.settle import make_controller
from skillmotion_runner.stepping import Episode, episode_steps
from skillmotion_runner.trackers.base import Tracker

REPLANNER_GROUP = "skillmotion.replanners"  # entry points: name -> factory(library path) -> Replanner
EVENT_KINDS = ("fall_predicted", "fall_dismissed", "recovery_takeover", "recovery_stable", "recovery_failed",
               "recovery_handback", "replan")
HANDBACK_MAX_ERROR_RAD = 0.1
"""Mean absolute joint error (rad) to the interrupted reference under which a stable robot is handed back
to its tracker without replanning: above the tracking error TWIST2 itself runs with (CHOREO's runs of
``bench long-horizon --perturb push --budget small`` average 0.057-0.081 rad), below the 0.12 rad a
robot LOCO caught from the shoved GMT walk stood at (replanned: tests/test_supervise.py)."""


@dataclass(frozen=True, kw_only=True)
class RecoveryPolicy:
    """How a supervised episode watches for falls and recovers (``to_dict``/``from_dict`` for records)."""

    predictor: PredictorConfig = DEFAULT_PREDICTOR
    recovery: RecoveryConfig = DEFAULT_RECOVERY
    confirm: ConfirmRule = PREDICTOR_ONLY  # when a prediction takes the robot from its tracker (at once)
    handback_max_error_rad: float = HANDBACK_MAX_ERROR_RAD  # a stable robot this near the reference resumes it
    lookahead: LookaheadConfig = NO_LOOKAHEAD  # a rollout on the nominal model confirms a takeover (skillmotion_runner.lookahead)

    def to_dict(self) -> dict[str, Any]:
        return {"predictor": self.predictor.to_dict(), "recovery": self.recovery.to_dict(),
                "confirm": self.confirm.to_dict(), "handback_max_error_rad": self.handback_max_error_rad,
                "lookahead": self.lookahead.to_dict()}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> RecoveryPolicy:
        unknown = sorted(set(doc) - {"predictor", "recovery", "confirm", "handback_max_error_rad", "lookahead"})
        if unknown:
            raise ValueError(f"recovery policy: unknown field {unknown[0]!r}")
        return cls(predictor=PredictorConfig.from_dict(doc.get("predictor", {})),
                   recovery=RecoveryConfig.from_dict(doc.get("recovery", {})),
                   confirm=ConfirmRule.from_dict(doc.get("confirm", {})),
                   handback_max_error_rad=float(doc.get("handback_max_error_rad", HANDBACK_MAX_ERROR_RAD)),
                   lookahead=LookaheadConfig.from_dict(doc.get("lookahead", {})))


DEFAULT_POLICY = RecoveryPolicy()
DEFAULT_CONFIG = EpisodeConfig()


def load_replanner(library: str, name: str = "library") -> Replanner:
    """The replanner registered as ``name`` in the ``skillmotion.replanners`` entry points, built on
    ``library`` (the runner does not import the composer: the application layer registers it)."""
    from importlib.metadata import entry_points
    from pathlib import Path

    from skillmotion_io.core.errors import UsageError

    found = [ep for ep in entry_points(group=REPLANNER_GROUP) if ep.name == name]
    if not found:
        raise UsageError(f"no replanner {name!r} is installed (entry-point group {REPLANNER_GROUP})", field="recover")
    return cast(Replanner, found[0].load()(Path(library)))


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
    unconfirmed: int = 0  # predictions that ended without a takeover
    lookaheads: int = 0  # rollouts run to confirm a prediction
    dismissed: int = 0  # predictions a rollout said the tracker would get through (no takeover then)
    takeovers: int = 0
    caught: int = 0
    failed: int = 0
    handbacks: int = 0
    replans: int = 0
    recoveries: list[dict[str, Any]] = field(default_factory=list)


def run_supervised(reference: Reference, tracker: Tracker, config: EpisodeConfig = DEFAULT_CONFIG,
                   loggers: tuple[EpisodeLogger, ...] = (), *, policy: RecoveryPolicy | None = None,
                   replanner: Replanner | None = None, plan: Sequence[str] | None = None,
                   recovery_tracker: Tracker | None = None,
                   make_predictor: Callable[[Scene, float, PredictorConfig], FallPredictor] = FallPredictor) -> Supervised:
    """One episode of ``reference``: routed when ``tracker`` is a ``RoutedTracker``, watched and recovered
    when ``policy`` is given (``replanner`` composes the rest of ``plan``, the skill labels in order;
    default: the reference's skill segment names). ``make_predictor(scene, control_dt, policy.predictor)``
    makes the episode's fall predictor (another than ``FallPredictor``: e.g. a benchmark's scheduled
    takeover)."""
    table = tracker if isinstance(tracker, RoutedTracker) else None
    routed = table  # the routed tracker of the current phase (a replan routes its remainder by plan index)
    scene = private_scene(tracker.spec) if (routed is not None or policy is not None) else None
    plan = list(plan) if plan is not None else [s.name for s in reference.segments if s.kind == "skill"]
    started = time.perf_counter()
    metrics = EpisodeMetrics(reference, phase_loggers(loggers, first=True, segment_offset=0))
    ep = Episode(reference, tracker.spec, config, observer=metrics, scene=scene)
    metrics.open(ep)
    tracker.reset(reference, ep.observation)
    phases = [Phase(reference, 0.0, 0, metrics, 0)]
    predictor = make_predictor(ep.scene, ep.dt, policy.predictor) if policy is not None else None
    controller = make_controller(policy.recovery, recovery_tracker) if policy is not None else None
    confirm = Confirmation(policy.confirm if policy else DEFAULT_CONFIRM, ep.dt)
    progress, counts = PlanProgress(plan), _Counts()
    extra_segments: list[tuple[int, SegmentOutcome]] = []  # (phase index it follows, recovery segment)
    driver: Tracker = tracker
    k0 = 0  # the control step at the current routed reference's time 0
    open_pred = False  # a prediction issued and not yet ended or confirmed
    next_look, dismissed = 0, False  # the step of the next look-ahead; whether this prediction was dismissed
    while not ep.done:
        if routed is not None:
            ev = routed.on_switch(ep.k - k0, ep.observation, ep.model, ep.perturb.motor_factor)
            if ev is not None:
                ep.spec = routed.spec  # the incoming tracker's decimation
                ep.emit(replace_time(ev, ep.t))
        advance(ep, driver)
        if predictor is None or ep.done:
            continue
        low = None if ep.ref_low_z is None else partial(ep.ref_low_z, ep.ref.frame)
        pred = predictor.update(ep.t, measure(ep.model, ep.data, ep.feet), ep.ref, low)
        take = confirm.update(pred is not None, ep.fall_condition is not None)
        if pred is None:
            counts.unconfirmed += open_pred
            open_pred = False
            continue
        if not open_pred:
            counts.predictions += 1
            open_pred, next_look, dismissed = True, ep.k, False
            ep.emit(Event(time=ep.t, kind="fall_predicted", text=f"{pred.cause} (since {pred.time:.2f} s)"))
        if not take:
            continue
        phase = phases[-1]
        if progress.exhausted(_base(phase.reference), ep.t - phase.t0):
            continue  # the skill has had its retry: a takeover could only end the plan, so the tracker goes on
        assert controller is not None and policy is not None
        if policy.lookahead.enabled:
            if ep.k < next_look:
                continue
            outlook = look_ahead(ep.spec, ep.data, driver, cast(Reference, ep.reference), ep.t,
                                 policy.lookahead.horizon_s)
            counts.lookaheads += 1
            if not outlook.falls:
                next_look = ep.k + max(1, int(round(policy.lookahead.every_s / ep.dt)))
                if not dismissed:
                    counts.dismissed += 1
                    dismissed = True
                    ep.emit(Event(time=ep.t, kind="fall_dismissed", text=f"{ep.spec.name} stays up for "
                                  f"{policy.lookahead.horizon_s:.2f} s in a look-ahead on the nominal model"))
                continue
            pred = Prediction(time=pred.time, values=pred.values,
                              cause=f"{pred.cause}; look-ahead: {outlook.cause} at {outlook.time:.2f} s")
        open_pred = False
        phase.cut_s = t_take = ep.t
        k_take = ep.k
        in_control = routed.trackers[routed.active] if routed is not None else \
            (driver.inner if isinstance(driver, Offset) else driver)
        cond = ep.fall_condition
        why = "with the fall condition: " + cond if cond is not None else \
            f"predicted for {t_take - pred.time:.2f} s"
        status = _recover(ep, controller, in_control, loggers, n_segments(phases) + len(extra_segments), counts, why)
        extra_segments.append((len(phases) - 1, SegmentOutcome(
            name=f"recovery ({controller.tracker.spec.name})", kind="recovery", completed=status.state == "stable",
            mean_joint_error=None, start_s=t_take, end_s=ep.t, reached=True)))
        counts.recoveries.append({"predicted": pred.to_dict(), "takeover_s": t_take, "confirmed": why,
                                  "controller": controller.kind, **controller.takeover_facts(), **status.to_dict()})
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
        base = _base(phase.reference)
        t_base = t_take - phase.t0  # the interrupted reference's time at the takeover
        error = pose_error(state, base, t_base)
        counts.recoveries[-1]["pose_error_rad"] = round(error, 4)
        if error <= policy.handback_max_error_rad:  # near the reference: resume it where it was left
            counts.handbacks += 1
            t0 = phase.t0 + (ep.t - t_take)
            ep.emit(Event(time=ep.t, kind="recovery_handback", text=f"{in_control.spec.name} resumes the reference "
                          f"at {t_base:.2f} s (mean joint error {error:.3f} rad)"))
            seg_offset = n_segments(phases) + len(extra_segments)
            delayed = cast(Reference, Delayed(base, t0))
            metrics = EpisodeMetrics(delayed, phase_loggers(loggers, first=False, segment_offset=seg_offset))
            phases.append(Phase(delayed, t0, phase.plan_offset, metrics, seg_offset, resume_s=t_base))
            _rebind(ep, delayed, base, metrics)
            if routed is not None:
                k0 += ep.k - k_take
                routed.resume(ep.k - k0, ep.observation)
                driver = Offset(routed, k0 * ep.dt)
            else:
                in_control.reset(cast(Reference, ShiftedReference(base, t_base)), ep.observation)
                driver = Offset(in_control, ep.t)
            _after_rebind(ep, driver, predictor, confirm)
            continue
        remaining = progress.remaining(phase.reference, t_base)
        if not remaining:
            ep.done = True  # nothing of the plan left: the episode ends where the recovery left it
            break
        if replanner is None:
            ep.failure, ep.done = "fall predicted and caught, but no replanner was given to resume the plan", True
            break
        fell_in = interrupted_asset(base, t_base)
        try:
            replanned = replanner.replan(remaining, state, name=f"{reference.name} (replan {counts.replans + 1})",
                                         avoid=(fell_in,) if fell_in else ())
        except Exception as exc:  # a remainder the composer cannot build ends the episode with its reason
            ep.failure, ep.done = f"replan failed: {getattr(exc, 'message', exc)}", True
            break
        counts.replans += 1
        ep.emit(Event(time=ep.t, kind="replan", text=f"from the measured state: {', '.join(remaining)} ("
                      + ", ".join(f"{s.kind} {s.name}" for s in replanned.segments) + ")"))
        seg_offset = n_segments(phases) + len(extra_segments)
        delayed = cast(Reference, Delayed(replanned, ep.t))
        metrics = EpisodeMetrics(delayed, phase_loggers(loggers, first=False, segment_offset=seg_offset))
        phases.append(Phase(delayed, ep.t, progress.offset, metrics, seg_offset))
        _rebind(ep, delayed, replanned, metrics)
        if table is not None:  # each remaining skill keeps the tracker the original table gave its plan index
            routed, k0 = table.for_remainder(replanned, progress.offset), ep.k
            routed.reset(replanned, ep.observation)
            driver = Offset(routed, ep.t)
        else:
            driver = Offset(in_control, ep.t)
            driver.reset(replanned, ep.observation)
        _after_rebind(ep, driver, predictor, confirm)
    record = combine(ep, phases, extra_segments, tracker, started, plan, policy is not None)
    for log in loggers:
        log.close(record)
    routing = _routing(table, reference, ep.dt) if table is not None else None
    recovery = None
    if policy is not None:
        done = plan_completed(phases, record, len(plan))
        recovery = {"predictions": counts.predictions, "unconfirmed": counts.unconfirmed,
                    "lookaheads": counts.lookaheads, "dismissed": counts.dismissed,
                    "takeovers": counts.takeovers, "caught": counts.caught, "failed": counts.failed,
                    "handbacks": counts.handbacks, "replans": counts.replans, "plan": plan, "plan_completed": done,
                    "recoveries": counts.recoveries, "policy": policy.to_dict()}
    return Supervised(record=record, routing=routing, recovery=recovery)


def replace_time(ev: Event, t: float) -> Event:
    """A routed phase's switch event on the episode's clock."""
    return ev if abs(ev.time - t) < 1e-9 else Event(time=t, kind=ev.kind, text=ev.text)


def _base(reference: Reference) -> Reference:
    return cast(Reference, reference.base) if isinstance(reference, Delayed) else reference


def pose_error(state: MeasuredState, reference: Reference, t: float) -> float:
    """Mean absolute joint error (rad) of a measured state to ``reference`` at its time ``t``."""
    return float(np.mean(np.abs(state.joint_pos - reference.at(t).joint_pos)))


def _recover(ep: Episode, controller: RecoveryController, in_control: Tracker, loggers: tuple[EpisodeLogger, ...],
             segment: int, counts: _Counts, why: str) -> RecoveryStatus:
    """The recovery controller in control from now until stable or failed (settling ``in_control``, or LOCO);
    the perturbation's pushes go on; steps logged."""
    t_take, k0 = ep.t, ep.k
    controller.takeover(ep.scene, ep.data, t_take, ep.spec, ep.perturb.motor_factor, tracker=in_control,
                        ref_state=ep.ref)
    counts.takeovers += 1
    ep.emit(Event(time=t_take, kind="recovery_takeover", text=f"{controller.describe(ep.spec.name)} ({why})"))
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
                             **_ghost(controller, hold_q, hold_pos, hold_quat))
            for log in loggers:
                log.step(rec)
        if status.state != "running":
            break
    ep.k = step  # the episode's clock continues past the recovery
    return status


def _ghost(controller: RecoveryController, q: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> dict[str, np.ndarray]:
    """What the logs show as the reference during a recovery: what the controller follows (settling: its
    settle reference), else the pose held at the takeover."""
    target = controller.following()
    if target is None:
        return {"ref_q": q, "ref_root_pos": pos, "ref_root_quat": quat}
    return {"ref_q": target.joint_pos, "ref_root_pos": target.root_pos, "ref_root_quat": target.root_quat}


def _rebind(ep: Episode, delayed: Reference, base: Reference, metrics: EpisodeMetrics) -> None:
    """The episode goes on with ``delayed`` (``base`` on its clock) from its current state and step count."""
    ep.reference, ep.ref_low_z = delayed, base.lowest_z
    ep.n_steps = episode_steps(delayed, ep.dt, ep.config.extra_time_s)
    ep.falls = FallDetector(control_dt=ep.dt)
    ep.fall, ep.ref, ep.observer = None, delayed.at(ep.t), metrics
    ep.done = ep.k >= ep.n_steps
    metrics.open(ep)


def _after_rebind(ep: Episode, driver: Tracker, predictor: FallPredictor, confirm: Confirmation) -> None:
    """The spec of the tracker now in control gets the model (the recovery handed back another's, or a
    replanned route starts with another), and the predictor and its confirmation start afresh."""
    if driver.spec is not ep.spec:
        ep.spec = driver.spec
        apply_spec(ep.model, ep.spec, ep.perturb.motor_factor)
    predictor.reset()
    confirm.reset()


def _routing(routed: RoutedTracker, reference: Reference, dt: float) -> dict[str, Any]:
    """Which tracker the table names for each segment, which ran in it (a hand-over inside a transition:
    both), and the switches."""
    ran = []
    for s in reference.segments:
        first, last = int(np.ceil(s.start_frame / reference.fps / dt - 1e-9)), int((s.end_frame - 1) / reference.fps / dt)
        ran.append(sorted({routed.spec_at(k).name for k in range(first, max(first, last) + 1)}))
    return {"segment_trackers": list(routed.per_segment), "ran": ran,
            "switches": [sw.to_dict() for sw in routed.schedule]}
