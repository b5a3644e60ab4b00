"""Supervised episodes: recovery from predicted falls, routed or not, in one episode record.

The stepping core (``skillmotion_runner.stepping.Episode``) runs one reference with one tracker. A
:class:`Supervisor` drives one such episode and, between its control steps, handles each event in a
method of its own:

* ``switch``: hands over between trackers at a routed composition's switches (``skillmotion_runner.routed``,
  as a routed episode without recovery does), each switch an event;
* ``prediction``: runs a ``FallPredictor`` after every step (``skillmotion_runner.recovery.predict``); on a
  prediction it emits ``fall_predicted``; it goes on to a takeover once the policy's ``ConfirmRule``
  confirms it (by default at once: the lead decides what can be caught) and, where the policy asks for
  it, a look-ahead on the nominal model shows the tracker falling (else ``fall_dismissed``);
* ``take_over``: the recovery controller takes over (``recovery_takeover``; by default the tracker in
  control settles to a stand, or holosoma LOCO steps: ``skillmotion_runner.recovery.controllers``) until the
  robot is stable (``recovery_stable``) or the recovery fails (timeout, fall), which ends the episode as
  a failure with its reason;
* ``hand_back``: when the stable robot stands within ``handback_max_error_rad`` (mean joint error) of
  the interrupted reference, the tracker resumes that reference where it was left, after the recovery's
  pause (``recovery_handback``, no replan);
* ``replan``: otherwise the ``Replanner`` it was handed composes the rest of the plan from the measured
  state (``replan``); the episode goes on with the same MjData, perturbation draw, step counter and
  loggers, on the replanned reference, so times continue and there is one MCAP and one Rerun recording.
  The interrupted skill is retried once (``skillmotion_runner.recovery.state.PlanProgress``), played by
  another asset of its label where the library has one (the replanner is told to avoid the asset the
  robot fell in). A prediction in a skill that has had its retry takes nothing over: a second
  interruption could only skip the skill and so fail the plan, while the tracker may yet get through;
* ``summary``: the record and the recovery's counts.

The record is the stepping core's, put together over the phases (before and after each replan;
segment times on the episode's clock, a ``recovery`` segment for each takeover;
``skillmotion_runner.recovery.state``). The success rule is unchanged in meaning: every planned skill of
the original plan completes (counted by plan index across replans, never from a replanned reference's
segments) and the episode neither falls nor fails. After a replan the tracker in control at the takeover
follows the replanned reference alone; a routed episode routes the replanned reference anew, each
remaining skill with the tracker the original table gives its plan index (``RoutedTracker.for_remainder``).
During a recovery the perturbation's pushes continue on schedule; observation noise and action delay do
not apply to LOCO.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any, cast

import numpy as np

from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.episode_metrics import EpisodeMetrics
from skillmotion_runner.execute import DEFAULT_EPISODE, advance
from skillmotion_runner.falls import FallDetector
from skillmotion_runner.logs.base import EpisodeLogger
from skillmotion_runner.records import Event, SegmentOutcome, StepRecord
from skillmotion_runner.recovery.config import DEFAULT_POLICY, PredictorConfig, RecoveryPolicy
from skillmotion_runner.recovery.controllers import make_controller
from skillmotion_runner.recovery.predict import Confirmation, FallPredictor, Prediction, look_ahead, measure
from skillmotion_runner.recovery.state import (
    Delayed,
    MeasuredState,
    Offset,
    Phase,
    PlanProgress,
    RecoveryStatus,
    Replanner,
    combine,
    interrupted_asset,
    n_segments,
    phase_loggers,
    plan_completed,
)
from skillmotion_runner.reference import Reference
from skillmotion_runner.routed import Supervised, hand_over, routing_summary
from skillmotion_runner.routing import RoutedTracker, ShiftedReference, apply_spec, private_scene
from skillmotion_runner.scene import Scene
from skillmotion_runner.stepping import Episode, episode_steps
from skillmotion_runner.trackers.base import Tracker

EVENT_KINDS = ("fall_predicted", "fall_dismissed", "recovery_takeover", "recovery_stable", "recovery_failed",
               "recovery_handback", "replan")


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


class Supervisor:
    """One watched episode of ``reference`` (module docstring), routed when ``tracker`` is a
    ``RoutedTracker``; :meth:`run` runs it once. ``replanner`` composes the rest of ``plan`` (the skill
    labels in order; default: the reference's skill segment names); ``recovery_tracker`` is LOCO's
    tracker for the controllers that use it (made when None); ``make_predictor(scene, control_dt,
    policy.predictor)`` makes the episode's fall predictor (another than ``FallPredictor``: e.g. a
    benchmark's scheduled takeover)."""

    def __init__(self, reference: Reference, tracker: Tracker, config: EpisodeConfig = DEFAULT_EPISODE,
                 loggers: tuple[EpisodeLogger, ...] = (), *, policy: RecoveryPolicy = DEFAULT_POLICY,
                 replanner: Replanner | None = None, plan: Sequence[str] | None = None,
                 recovery_tracker: Tracker | None = None,
                 make_predictor: Callable[[Scene, float, PredictorConfig], FallPredictor] = FallPredictor) -> None:
        self.reference, self.tracker, self.loggers = reference, tracker, loggers
        self.policy, self.replanner = policy, replanner
        self.table = tracker if isinstance(tracker, RoutedTracker) else None
        self.routed = self.table  # the routed tracker of the current phase (a replan routes its remainder by plan index)
        scene = private_scene(tracker.spec)  # a recovery may switch the model's physics
        self.plan = list(plan) if plan is not None else [s.name for s in reference.segments if s.kind == "skill"]
        self.started = time.perf_counter()
        metrics = EpisodeMetrics(reference, phase_loggers(loggers, first=True, segment_offset=0))
        self.ep = ep = Episode(reference, tracker.spec, config, observer=metrics, scene=scene)
        metrics.open(ep)
        tracker.reset(reference, ep.observation)
        self.phases = [Phase(reference, 0.0, 0, metrics, 0)]
        self.predictor = make_predictor(ep.scene, ep.dt, policy.predictor)
        self.controller = make_controller(policy.recovery, recovery_tracker)
        self.confirm = Confirmation(policy.confirm, ep.dt)
        self.progress, self.counts = PlanProgress(self.plan), _Counts()
        self.extra_segments: list[tuple[int, SegmentOutcome]] = []  # (phase index it follows, recovery segment)
        self.driver: Tracker = tracker
        self.in_control: Tracker = tracker  # the tracker in control at the last takeover
        self.k0 = 0  # the control step at the current routed reference's time 0
        self.open_pred = False  # a prediction issued and not yet ended or confirmed
        self.next_look, self.dismissed = 0, False  # the step of the next look-ahead; whether this prediction was
        #                                            dismissed
        self.t_take, self.k_take = 0.0, 0  # the last takeover's episode time and step

    def run(self) -> Supervised:
        """The episode to its end, its events handled as they come (module docstring)."""
        ep = self.ep
        while not ep.done:
            self.switch()
            advance(ep, self.driver)
            if ep.done:
                continue
            pred = self.prediction()
            if pred is None:
                continue
            status = self.take_over(pred)
            if status is None:
                continue
            state = self.hand_back(status)
            if state is not None:
                self.replan(state)
        return self.summary()

    def switch(self) -> None:
        """Before a control step: the hand-over a routed phase has due now."""
        if self.routed is not None:
            hand_over(self.ep, self.routed, self.ep.k - self.k0)

    def prediction(self) -> Prediction | None:
        """After a control step: the predictor's verdict, counted and announced (``fall_predicted``) once per
        prediction; the prediction to take over on, or None (no prediction, not confirmed, the skill's retry
        spent, or a look-ahead that stays up)."""
        ep, counts = self.ep, self.counts
        low = None if ep.ref_low_z is None else partial(ep.ref_low_z, ep.ref.frame)
        pred = self.predictor.update(ep.t, measure(ep.model, ep.data, ep.feet), ep.ref, low)
        take = self.confirm.update(pred is not None, ep.fall_condition is not None)
        if pred is None:
            counts.unconfirmed += self.open_pred
            self.open_pred = False
            return None
        if not self.open_pred:
            counts.predictions += 1
            self.open_pred, self.next_look, self.dismissed = True, ep.k, False
            ep.emit(Event(time=ep.t, kind="fall_predicted", text=f"{pred.cause} (since {pred.time:.2f} s)"))
        if not take:
            return None
        phase = self.phases[-1]
        if self.progress.exhausted(_base(phase.reference), ep.t - phase.t0):
            return None  # the skill has had its retry: a takeover could only end the plan, so the tracker goes on
        return self.looked_ahead(pred) if self.policy.lookahead.enabled else pred

    def looked_ahead(self, pred: Prediction) -> Prediction | None:
        """``pred`` once a rollout on the nominal model falls (``predict.look_ahead``), with its cause; None
        before the next rollout is due, or when it stays up (``fall_dismissed``, once per prediction)."""
        ep, ahead = self.ep, self.policy.lookahead
        if ep.k < self.next_look:
            return None
        outlook = look_ahead(ep.spec, ep.data, self.driver, cast(Reference, ep.reference), ep.t, ahead.horizon_s)
        self.counts.lookaheads += 1
        if not outlook.falls:
            self.next_look = ep.k + max(1, int(round(ahead.every_s / ep.dt)))
            if not self.dismissed:
                self.counts.dismissed += 1
                self.dismissed = True
                ep.emit(Event(time=ep.t, kind="fall_dismissed", text=f"{ep.spec.name} stays up for "
                              f"{ahead.horizon_s:.2f} s in a look-ahead on the nominal model"))
            return None
        return Prediction(time=pred.time, values=pred.values,
                          cause=f"{pred.cause}; look-ahead: {outlook.cause} at {outlook.time:.2f} s")

    def take_over(self, pred: Prediction) -> RecoveryStatus | None:
        """The recovery controller in control until the robot is stable (its status) or the recovery fails
        (None: the episode ends with the reason); a ``recovery`` segment and an entry in the record each."""
        ep, counts, controller = self.ep, self.counts, self.controller
        self.open_pred = False
        phase = self.phases[-1]
        phase.cut_s = self.t_take = t_take = ep.t
        self.k_take = ep.k
        if self.routed is not None:
            self.in_control = self.routed.trackers[self.routed.active]
        else:
            self.in_control = self.driver.inner if isinstance(self.driver, Offset) else self.driver
        cond = ep.fall_condition
        why = "with the fall condition: " + cond if cond is not None else \
            f"predicted for {t_take - pred.time:.2f} s"
        status = self.recover(why)
        self.extra_segments.append((len(self.phases) - 1, SegmentOutcome(
            name=f"recovery ({controller.tracker.spec.name})", kind="recovery", completed=status.state == "stable",
            mean_joint_error=None, start_s=t_take, end_s=ep.t, reached=True)))
        counts.recoveries.append({"predicted": pred.to_dict(), "takeover_s": t_take, "confirmed": why,
                                  "controller": controller.kind, **controller.takeover_facts(), **status.to_dict()})
        if status.state != "stable":
            counts.failed += 1
            ep.emit(Event(time=ep.t, kind="recovery_failed", text=status.reason))
            ep.failure, ep.done = f"recovery failed: {status.reason}", True
            return None
        counts.caught += 1
        return status

    def recover(self, why: str) -> RecoveryStatus:
        """The controller's steps from the takeover until stable or failed (settling the tracker in control,
        or LOCO); the perturbation's pushes go on; each step logged."""
        ep, controller, loggers = self.ep, self.controller, self.loggers
        segment = n_segments(self.phases) + len(self.extra_segments)
        t_take, k0 = ep.t, ep.k
        controller.takeover(ep.scene, ep.data, t_take, ep.spec, ep.perturb.motor_factor, tracker=self.in_control,
                            ref_state=ep.ref)
        self.counts.takeovers += 1
        ep.emit(Event(time=t_take, kind="recovery_takeover", text=f"{controller.describe(ep.spec.name)} ({why})"))
        hold = {"ref_q": ep.proprio.q, "ref_root_pos": ep.proprio.root_pos, "ref_root_quat": ep.proprio.root_quat}
        step = k0
        while True:
            for ev in ep.perturb.before_physics(ep.data, step):  # perturbation hook: pushes on schedule
                ep.emit(ev)
            status = controller.step()
            step += 1
            if loggers:
                d, target = ep.data, controller.following()
                ghost = hold if target is None else {"ref_q": target.joint_pos, "ref_root_pos": target.root_pos,
                                                     "ref_root_quat": target.root_quat}
                rec = StepRecord(step=step - 1, time=step * ep.dt, q=d.qpos[ep.scene.joint_qpos].copy(),
                                 qd=d.qvel[ep.scene.joint_dof].copy(), target=d.ctrl.copy(),
                                 action=np.zeros(d.ctrl.shape), torque=d.actuator_force.copy(),
                                 root_pos=d.qpos[0:3].copy(), root_quat=d.qpos[3:7].copy(),
                                 body_pos=d.xpos[1:].copy(), body_quat=d.xquat[1:].copy(),
                                 contacts=ep.contacts.classify(d)[0], ref_frame=ep.ref.frame, segment=segment,
                                 **ghost)
                for log in loggers:
                    log.step(rec)
            if status.state != "running":
                break
        ep.k = step  # the episode's clock continues past the recovery
        return status

    def hand_back(self, status: RecoveryStatus) -> MeasuredState | None:
        """The stable robot back from the controller (``recovery_stable``); near the interrupted reference its
        tracker resumes it where it was left, after the recovery's pause (``recovery_handback``: None), else
        the measured state to replan from."""
        ep, in_control = self.ep, self.in_control
        state = self.controller.hand_back()
        ep.emit(Event(time=ep.t, kind="recovery_stable",
                      text=f"stable for {status.stable_s:.2f} s after {status.elapsed_s:.2f} s; {in_control.spec.name} "
                           "back in control"))
        phase = self.phases[-1]
        base = _base(phase.reference)
        t_base = self.t_take - phase.t0  # the interrupted reference's time at the takeover
        error = pose_error(state, base, t_base)
        self.counts.recoveries[-1]["pose_error_rad"] = round(error, 4)
        if not error <= self.policy.handback_max_error_rad:
            return state
        self.counts.handbacks += 1
        ep.emit(Event(time=ep.t, kind="recovery_handback", text=f"{in_control.spec.name} resumes the reference "
                      f"at {t_base:.2f} s (mean joint error {error:.3f} rad)"))
        self.new_phase(base, phase.t0 + (ep.t - self.t_take), phase.plan_offset, resume_s=t_base)
        if self.routed is not None:
            self.k0 += ep.k - self.k_take
            self.routed.resume(ep.k - self.k0, ep.observation)
            self.driver = Offset(self.routed, self.k0 * ep.dt)
        else:
            in_control.reset(cast(Reference, ShiftedReference(base, t_base)), ep.observation)
            self.driver = Offset(in_control, ep.t)
        self.after_new_phase()
        return None

    def replan(self, state: MeasuredState) -> None:
        """The rest of the plan composed from ``state`` (``replan``), the interrupted skill retried once, and
        the episode going on with it; nothing left, no replanner, or a remainder the replanner cannot
        compose ends the episode."""
        ep, phase = self.ep, self.phases[-1]
        base, t_base = _base(phase.reference), self.t_take - phase.t0
        remaining = self.progress.remaining(phase.reference, t_base)
        if not remaining:
            ep.done = True  # nothing of the plan left: the episode ends where the recovery left it
            return
        if self.replanner is None:
            ep.failure, ep.done = "fall predicted and caught, but no replanner was given to resume the plan", True
            return
        fell_in = interrupted_asset(base, t_base)
        try:
            replanned = self.replanner.replan(remaining, state,
                                              name=f"{self.reference.name} (replan {self.counts.replans + 1})",
                                              avoid=(fell_in,) if fell_in else ())
        except Exception as exc:  # a remainder the composer cannot build ends the episode with its reason
            ep.failure, ep.done = f"replan failed: {getattr(exc, 'message', exc)}", True
            return
        self.counts.replans += 1
        ep.emit(Event(time=ep.t, kind="replan", text=f"from the measured state: {', '.join(remaining)} ("
                      + ", ".join(f"{s.kind} {s.name}" for s in replanned.segments) + ")"))
        self.new_phase(replanned, ep.t, self.progress.offset)
        if self.table is not None:  # each remaining skill keeps the tracker the original table gave its plan index
            self.routed, self.k0 = self.table.for_remainder(replanned, self.progress.offset), ep.k
            self.routed.reset(replanned, ep.observation)
            self.driver = Offset(self.routed, ep.t)
        else:
            self.driver = Offset(self.in_control, ep.t)
            self.driver.reset(replanned, ep.observation)
        self.after_new_phase()

    def new_phase(self, base: Reference, t0: float, plan_offset: int, resume_s: float | None = None) -> None:
        """The episode goes on with ``base`` from episode time ``t0`` (a phase of its own, with its metrics),
        from its current state and step count."""
        ep, seg_offset = self.ep, n_segments(self.phases) + len(self.extra_segments)
        delayed = cast(Reference, Delayed(base, t0))
        metrics = EpisodeMetrics(delayed, phase_loggers(self.loggers, first=False, segment_offset=seg_offset))
        self.phases.append(Phase(delayed, t0, plan_offset, metrics, seg_offset, resume_s=resume_s))
        ep.reference, ep.ref_low_z = delayed, base.lowest_z
        ep.n_steps = episode_steps(delayed, ep.dt, ep.config.extra_time_s)
        ep.falls = FallDetector(control_dt=ep.dt)
        ep.fall, ep.ref, ep.observer = None, delayed.at(ep.t), metrics
        ep.done = ep.k >= ep.n_steps
        metrics.open(ep)

    def after_new_phase(self) -> None:
        """The spec of the tracker now in control gets the model (the recovery handed back another's, or a
        replanned route starts with another), and the predictor and its confirmation start afresh."""
        ep = self.ep
        if self.driver.spec is not ep.spec:
            ep.spec = self.driver.spec
            apply_spec(ep.model, ep.spec, ep.perturb.motor_factor)
        self.predictor.reset()
        self.confirm.reset()

    def summary(self) -> Supervised:
        """The record over the phases (the loggers closed with it), the routing, and the recovery's part:
        the counts, the plan and which of its skills completed, each recovery, the policy."""
        ep, counts, plan = self.ep, self.counts, self.plan
        record = combine(ep, self.phases, self.extra_segments, self.tracker, self.started, plan, True)
        for log in self.loggers:
            log.close(record)
        routing = routing_summary(self.table, self.reference, ep.dt) if self.table is not None else None
        recovery = {"predictions": counts.predictions, "unconfirmed": counts.unconfirmed,
                    "lookaheads": counts.lookaheads, "dismissed": counts.dismissed,
                    "takeovers": counts.takeovers, "caught": counts.caught, "failed": counts.failed,
                    "handbacks": counts.handbacks, "replans": counts.replans, "plan": plan,
                    "plan_completed": plan_completed(self.phases, record, len(plan)),
                    "recoveries": counts.recoveries, "policy": self.policy.to_dict()}
        return Supervised(record=record, routing=routing, recovery=recovery)


def _base(reference: Reference) -> Reference:
    return cast(Reference, reference.base) if isinstance(reference, Delayed) else reference


def pose_error(state: MeasuredState, reference: Reference, t: float) -> float:
    """Mean absolute joint error (rad) of a measured state to ``reference`` at its time ``t``."""
    return float(np.mean(np.abs(state.joint_pos - reference.at(t).joint_pos)))
