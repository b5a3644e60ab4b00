"""What an episode adds up as it runs, and the record it ends with; the loggers are fed from here.

One :class:`EpisodeMetrics` observes one :class:`skillmotion_runner.stepping.Episode`: per control step
the joint error, torques and saturation, the per-segment error and joint jumps, segment and
seam events, and (when loggers are attached) a ``StepRecord``; at the end the
``EpisodeRecord``. Whichever driver advanced the episode (one at a time or a batch), the
record is built by the same lines from the same numbers.
"""

from __future__ import annotations

import time

import numpy as np

from skillmotion_runner.g1_constants import JOINT_NAMES
from skillmotion_runner.logs.base import EpisodeLogger
from skillmotion_runner.records import (
    ENTRY_STEPS,
    EpisodeHeader,
    EpisodeRecord,
    Event,
    SegmentOutcome,
    StepRecord,
)
from skillmotion_runner.reference import Reference
from skillmotion_runner.safety import SATURATION_FRACTION, SafetyMeter
from skillmotion_runner.stepping import Episode

SEAM_KINDS = ("seam", "bridge", "exit")


def episode_header(ep: Episode, reference: Reference) -> EpisodeHeader:
    spec = ep.spec
    return EpisodeHeader(asset=reference.name, tracker=spec.name, seed=ep.config.seed, control_dt=spec.control_dt,
                         physics_dt=spec.physics_dt, joint_names=JOINT_NAMES,
                         body_names=ep.scene.body_names, segments=reference.segments, reference_fps=reference.fps,
                         reference_frames=reference.num_frames)


class EpisodeMetrics:
    """The observer ``run_episode`` and the batch driver attach to an episode on a ``Reference``."""

    def __init__(self, reference: Reference, loggers: tuple[EpisodeLogger, ...] = ()) -> None:
        self.reference, self.loggers = reference, loggers
        n_seg = len(reference.segments)
        self.errors: list[float] = []
        self.torque_abs_sum = self.torque_abs_max = self.saturated = 0.0
        self.seg_err = np.zeros(n_seg)
        self.seg_n = np.zeros(n_seg)
        self.seg_dq = [-1.0] * n_seg  # -1: no step in that segment yet
        self.seg_entry_dq = [-1.0] * n_seg
        self.is_seam = [s.kind in SEAM_KINDS for s in reference.segments]
        self.seam_dq: float | None = None
        self.events: list[Event] = []
        self.last_segment = -1
        self.prev_q: np.ndarray | None = None
        self.force_limit: np.ndarray = np.zeros(0)  # set by open
        self.safety: SafetyMeter | None = None
        self.started = 0.0

    def open(self, ep: Episode) -> None:
        """Before the first step: loggers get the header; the wall clock starts."""
        # a view of the model's force limits: those of the spec in control (a hand-over rewrites them in place,
        # skillmotion_runner.routing.apply_spec), times the drawn motor strength when perturbed
        self.force_limit = ep.model.actuator_forcerange[:, 1]
        self.safety = SafetyMeter.for_scene(ep.scene, len(self.reference.segments), ep.dt)  # safety hook
        self.prev_q = ep.proprio.q
        header = episode_header(ep, self.reference)
        for log in self.loggers:
            log.open(header)
        self.started = time.perf_counter()

    def event(self, ev: Event) -> None:
        self.events.append(ev)
        for log in self.loggers:
            log.event(ev)

    def step(self, ep: Episode, feet: np.ndarray) -> None:
        reference, proprio, ref, d = self.reference, ep.proprio, ep.ref, ep.data
        k, t_end = ep.k - 1, ep.t
        torque = d.actuator_force.copy()
        err = float(np.abs(proprio.q - ref.joint_pos).mean())
        self.errors.append(err)
        abs_torque = np.abs(torque)
        self.torque_abs_sum += float(abs_torque.mean())
        self.torque_abs_max = max(self.torque_abs_max, float(abs_torque.max()))
        self.saturated += float((abs_torque >= self.force_limit * SATURATION_FRACTION).mean())
        seg = int(reference.segment_of_frame[min(ref.frame, reference.num_frames - 1)])
        self.seg_err[seg] += err
        self.seg_n[seg] += 1
        jump_now = float(np.abs(proprio.q - self.prev_q).max())
        self.seg_dq[seg] = max(self.seg_dq[seg], jump_now)
        if self.seg_n[seg] <= ENTRY_STEPS:
            self.seg_entry_dq[seg] = max(self.seg_entry_dq[seg], jump_now)
        if self.safety is not None:  # safety hook
            self.safety.update(seg, self.seg_n[seg] <= ENTRY_STEPS, d, feet)
        if seg != self.last_segment:
            s = reference.segments[seg]
            ep.emit(Event(time=t_end, kind="seam" if s.kind in SEAM_KINDS else "segment_start",
                          text=s.name if s.kind in s.name.split() else f"{s.kind} {s.name}"))  # no "seam seam into"
            self.last_segment = seg
        if self.is_seam[seg]:
            self.seam_dq = jump_now if self.seam_dq is None else max(self.seam_dq, jump_now)
        self.prev_q = proprio.q
        if self.loggers:
            record = StepRecord(step=k, time=t_end, q=proprio.q, qd=proprio.qd, target=np.asarray(ep.target),
                                action=np.asarray(ep.action), torque=torque, root_pos=proprio.root_pos,
                                root_quat=proprio.root_quat, body_pos=d.xpos[1:].copy(),
                                body_quat=d.xquat[1:].copy(), contacts=feet, ref_frame=ref.frame, segment=seg,
                                ref_q=ref.joint_pos, ref_root_pos=ref.root_pos, ref_root_quat=ref.root_quat)
            for log in self.loggers:
                log.step(record)

    def outcomes(self, fail_t: float | None) -> tuple[SegmentOutcome, ...]:
        """Each segment's outcome had the episode ended at reference time ``fail_t`` (None: it completed)."""
        return self._outcomes(fail_t)

    def _outcomes(self, fail_t: float | None) -> tuple[SegmentOutcome, ...]:
        reference, out = self.reference, []
        for i, s in enumerate(reference.segments):
            seg_start_t = s.start_frame / reference.fps
            seg_end_t = (s.end_frame - 1) / reference.fps
            completed = fail_t is None or fail_t > seg_end_t
            reached = fail_t is None or fail_t > seg_start_t
            n = self.seg_n[i]
            out.append(SegmentOutcome(name=s.name, kind=s.kind, completed=bool(completed),
                                      mean_joint_error=float(self.seg_err[i] / n) if n else None,
                                      start_s=seg_start_t, end_s=seg_end_t, reached=bool(reached),
                                      dq_max=self.seg_dq[i] if self.seg_dq[i] >= 0 else None,
                                      entry_dq=self.seg_entry_dq[i] if self.seg_entry_dq[i] >= 0 else None,
                                      safety=self.safety.segment(i) if self.safety else None,  # safety hook
                                      entry_safety=self.safety.entry(i) if self.safety else None))
        return tuple(out)

    def finish(self, ep: Episode, tracker: str | None = None) -> EpisodeRecord:
        """The episode's record, naming ``tracker`` (default: the spec in control at the end; a routed
        episode names the one it started with); loggers are closed with it."""
        wall = time.perf_counter() - self.started
        reference, fall, failure = self.reference, ep.fall, ep.failure
        steps_done = ep.k
        end_t = steps_done * ep.dt
        fail_t = fall[0] if fall else (end_t if failure else None)
        ran = np.array(self.errors)
        final_ref = reference.at(end_t)
        record = EpisodeRecord(
            asset=reference.name, tracker=tracker or ep.spec.name, seed=ep.config.seed,
            success=fall is None and failure is None, fall_time=fail_t, fall_cause=fall[1] if fall else failure,
            duration_s=end_t,
            reference_duration_s=reference.duration_s,
            mean_joint_error=float(ran.mean()) if steps_done else float("nan"),
            max_joint_error=float(ran.max()) if steps_done else float("nan"),
            root_drift_m=float(np.linalg.norm(ep.proprio.root_pos[:2] - final_ref.root_pos[:2])),
            torque_mean_abs=self.torque_abs_sum / max(steps_done, 1), torque_max_abs=self.torque_abs_max,
            torque_saturation=self.saturated / max(steps_done, 1), seam_dq_max=self.seam_dq,
            segments=self._outcomes(fail_t), events=tuple(self.events), wall_s=wall)
        for log in self.loggers:
            log.close(record)
        return record
