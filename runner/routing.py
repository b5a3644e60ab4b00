"""Executing a routed composition: each segment by its own tracker, handed over inside transitions.

A routed composed asset names a tracker per segment (SPEC.md section 5; the CHOREO paper's
k_i per skill, transitions carrying the incoming skill's). :class:`RoutedTracker` is one
``Tracker`` that delegates each control step to the tracker in control and, at each
:class:`Switch` of its schedule, warm-starts the incoming one: it is reset on the reference
shifted to the current time, so its history, last action and anchors (TWIST2's observation
history, holosoma WBT's yaw anchors, LOCO's gait phase) start from the current proprioception
and the reference at the current time, as at the start of an episode.

Trackers differ in physics: TWIST2 steps 1 ms x 20 per 20 ms control step, holosoma 5 ms x 4,
with different gains, effort limits and armature. A hand-over therefore also changes the
scene: :func:`apply_spec` rewrites the actuators' PD gains and force ranges, the joints'
armature and ``opt.timestep`` of the episode's model in place (a private copy,
:func:`private_scene`: compiled scenes are cached and shared), and the episode takes the
incoming spec's decimation from then on. Control rates must agree (all built-in trackers
run at 50 Hz): the control step is the episode's clock.

The episode loop drives it with these calls::

    routed = RoutedTracker.for_asset(asset, reference, default=tracker_name)  # SKM803 if unavailable
    ep = Episode(reference, routed.spec, config, scene=private_scene(routed.spec))
    routed.reset(reference, ep.proprio)
    while not ep.done:
        event = routed.on_switch(ep.k, ep.proprio, ep.model, ep.perturb.motor_factor)  # None unless due now
        if event is not None:
            ep.spec = routed.spec  # the incoming tracker's decimation (and kinematic flag)
            ep.emit(event)
        ep.apply(*routed.act(ep.t, ep.proprio))
        if ep.needs_physics:
            ep.physics()
        ep.after_physics()

``spec_at(step)`` says which spec is in control at any step without stepping (for a batch
driver that plans its physics, or for metrics that use the effort limits).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import mujoco
import numpy as np

from skillmotion_io.core.errors import SkillMotionError
from skillmotion_io.core.records import JsonRecord
from skillmotion_io.model import SkillAsset
from skillmotion_runner.records import Event, Segment
from skillmotion_runner.reference import Reference, RefState
from skillmotion_runner.scene import Scene, build_scene
from skillmotion_runner.trackers import Proprio, Tracker, TrackerSpec, make_tracker

TRANSITION_KINDS = ("seam", "bridge", "blend")
SWITCH_EVENT = "tracker_switch"


class RoutingError(SkillMotionError):
    """A routed reference cannot be executed: a segment's tracker is not available, or the trackers
    it routes between disagree on the control rate."""

    code = "SKM803"


@dataclass(frozen=True, kw_only=True)
class Switch(JsonRecord, coerce=False):
    """A hand-over from one tracker to the next, at the start of control step ``step``."""

    step: int
    time_s: float  # step x control_dt
    frame: int  # the reference frame the hand-over was placed at
    segment: int  # index of the segment that frame lies in
    from_tracker: str
    to_tracker: str


def segment_trackers(asset: SkillAsset) -> tuple[str | None, ...] | None:
    """The tracker each segment of a composed asset names (None where one names none), in the order of
    ``Reference.of_asset(asset).segments``; None for an asset without a segment table."""
    comp = asset.semantic.provenance.composition
    return None if comp is None else tuple(s.tracker for s in comp.segments)


def handover_frame(segments: Sequence[Segment], skill_before: int, skill_after: int) -> int:
    """Where to hand over between two skills: the start of a bridge's standing segment (the robot at
    rest, the whole stand to settle in), else the middle of the transition, else the incoming skill's
    first frame (no transition: direct concatenation)."""
    between = segments[skill_before + 1:skill_after]
    standing = [s for s in between if s.kind == "bridge"]
    if standing:
        return standing[0].start_frame
    if between:
        return (between[0].start_frame + between[-1].end_frame) // 2
    return segments[skill_after].start_frame


def switch_schedule(segments: Sequence[Segment], trackers: Sequence[str], fps: float,
                    control_dt: float) -> tuple[Switch, ...]:
    """Hand-overs between consecutive skills whose trackers differ (``trackers``: one per segment)."""
    skills = [i for i, s in enumerate(segments) if s.kind == "skill"] or [0]
    out: list[Switch] = []
    current = trackers[0]
    for a, b in zip(skills, skills[1:]):
        if trackers[b] == current:
            continue
        frame = handover_frame(segments, a, b)
        step = int(np.ceil(frame / fps / control_dt - 1e-9))
        seg = next(i for i, s in enumerate(segments) if s.start_frame <= frame < s.end_frame)
        out.append(Switch(step=step, time_s=round(step * control_dt, 9), frame=frame, segment=seg,
                          from_tracker=current, to_tracker=trackers[b]))
        current = trackers[b]
    return tuple(out)


def apply_spec(model: mujoco.MjModel, spec: TrackerSpec, motor_factor: np.ndarray | None = None) -> None:
    """Make ``model`` (a scene built by ``skillmotion_runner.scene``, actuator i on joint i of the tracker order)
    simulate ``spec``'s physics: PD gains, force ranges, armature and the physics time step.

    ``motor_factor`` (per actuator; ``skillmotion_runner.perturb.Perturbation.motor_factor``) is the episode's
    drawn motor strength: the gains and force limits are the spec's times it, so a hand-over keeps
    the perturbation instead of replacing it."""
    scale = np.ones(model.nu) if motor_factor is None else np.asarray(motor_factor, dtype=np.float64)
    kp, kd = np.asarray(spec.kp) * scale, np.asarray(spec.kd) * scale
    effort = np.asarray(spec.effort_limit) * scale
    cfg = spec.scene_config()
    model.actuator_gainprm[:, 0] = kp
    model.actuator_biasprm[:, 0:3] = np.stack([np.zeros_like(kp), -kp, -kd], axis=1)
    model.actuator_forcerange[:] = np.stack([-effort, effort], axis=1)
    dofs = model.jnt_dofadr[model.actuator_trnid[:, 0]]
    model.dof_armature[dofs] = np.asarray(cfg.armature)
    model.opt.timestep = cfg.physics_dt
    mujoco.mj_setConst(model, mujoco.MjData(model))  # armature enters the constants compiled at qpos0


def private_scene(spec: TrackerSpec) -> Scene:
    """A scene for ``spec`` whose model this episode may change (``build_scene``'s are shared)."""
    base = build_scene(spec.scene_config())
    return replace(base, model=copy.deepcopy(base.model))


class ShiftedReference:
    """The reference seen from time ``t0``: ``at(t)`` is the original's ``at(t0 + t)``."""

    def __init__(self, base: Reference, t0: float) -> None:
        self.base, self.t0 = base, t0

    def at(self, t: float) -> RefState:
        return self.base.at(self.t0 + t)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.base, name)


class RoutedTracker(Tracker):
    """One tracker per segment of ``reference``, handed over at ``schedule``'s switches."""

    def __init__(self, reference: Reference, trackers: Mapping[str, Tracker], per_segment: Sequence[str]) -> None:
        if len(per_segment) != len(reference.segments):
            raise RoutingError(f"{len(per_segment)} trackers for {len(reference.segments)} segments",
                               field="composition.segments")
        rates = {name: t.spec.control_dt for name, t in trackers.items()}
        if len(set(rates.values())) > 1:
            raise RoutingError("the routed trackers run at different control rates ("
                               + ", ".join(f"{n} {1 / dt:g} Hz" for n, dt in rates.items()) + ")",
                               field="composition.segments")
        self.trackers = dict(trackers)
        self.per_segment = tuple(per_segment)
        self.initial = self.per_segment[0]
        self.control_dt = next(iter(rates.values()))
        self.schedule = switch_schedule(reference.segments, self.per_segment, reference.fps, self.control_dt)
        self.spec = self.trackers[self.initial].spec
        self.reference = reference
        self._active, self._t0, self._next = self.initial, 0.0, 0

    @classmethod
    def for_asset(cls, asset: SkillAsset, reference: Reference | None = None, *, default: str = "twist2",
                  make: Callable[[str], Tracker] = make_tracker) -> RoutedTracker:
        """The routed tracker for a composed asset (segments without a tracker: ``default``); a tracker
        that cannot be made (unknown name, policy missing) is a ``RoutingError`` naming the segment."""
        reference = reference or Reference.of_asset(asset)
        named = segment_trackers(asset) or (None,) * len(reference.segments)
        per_segment = [n or default for n in named]
        trackers: dict[str, Tracker] = {}
        for i, name in enumerate(per_segment):
            if name in trackers:
                continue
            try:
                trackers[name] = make(name)
            except SkillMotionError as exc:
                raise RoutingError(f"segment {i} ({reference.segments[i].name!r}) names tracker {name!r}, which "
                                   f"is not available: {exc.message}", path=asset.id,
                                   field=f"semantic.provenance.composition.segments.{i}.tracker") from exc
        return cls(reference, trackers, per_segment)

    def for_remainder(self, reference: Reference, first_skill: int) -> RoutedTracker:
        """The routed tracker for a replanned ``reference`` whose first skill is this table's skill
        ``first_skill`` (plan index): each of its skills keeps the tracker this table gives that plan
        index, a transition the incoming skill's, segments after the last skill the last one's; the
        same tracker instances (each reset when it takes control)."""
        mine = [self.per_segment[i] for i, s in enumerate(self.reference.segments) if s.kind == "skill"]
        if not mine:
            raise RoutingError("the routed reference has no skill segment to take trackers from",
                               field="composition.segments")
        kinds = [s.kind for s in reference.segments]
        per_skill = [mine[min(first_skill + k, len(mine) - 1)] for k in range(sum(k == "skill" for k in kinds))]
        per_segment, k = [], 0
        for kind in kinds:
            per_segment.append(per_skill[min(k, len(per_skill) - 1)] if per_skill else mine[-1])
            k += kind == "skill"
        return RoutedTracker(reference, self.trackers, per_segment)

    def resume(self, step: int, proprio: Proprio, model: mujoco.MjModel | None = None,
               motor_factor: np.ndarray | None = None) -> None:
        """Warm-start the tracker in control at control step ``step`` of the reference (after another
        controller held the robot: a recovery), as a hand-over would, with its physics on ``model``."""
        t = step * self.control_dt
        self.trackers[self._active].reset(ShiftedReference(self.reference, t), proprio)  # type: ignore[arg-type]
        self._t0 = t
        if model is not None:
            apply_spec(model, self.spec, motor_factor)

    @property
    def active(self) -> str:
        """The name of the tracker in control."""
        return self._active

    def spec_at(self, step: int) -> TrackerSpec:
        """The spec in control during control step ``step``."""
        name = self.initial
        for sw in self.schedule:
            if sw.step <= step:
                name = sw.to_tracker
        return self.trackers[name].spec

    def reset(self, reference: Reference, proprio: Proprio) -> None:
        self.reference = reference
        self._active, self._t0, self._next = self.initial, 0.0, 0
        self.spec = self.trackers[self.initial].spec
        self.trackers[self.initial].reset(reference, proprio)

    def on_switch(self, step: int, proprio: Proprio, model: mujoco.MjModel | None = None,
                  motor_factor: np.ndarray | None = None) -> Event | None:
        """Before control step ``step``: when a hand-over is due, warm-start the incoming tracker from
        ``proprio`` and the reference now, give ``model`` its physics (times the episode's drawn
        ``motor_factor``, see ``apply_spec``), and return the event to record."""
        if self._next >= len(self.schedule) or self.schedule[self._next].step > step:
            return None
        sw = self.schedule[self._next]
        self._next += 1
        t = step * self.control_dt
        incoming = self.trackers[sw.to_tracker]
        incoming.reset(ShiftedReference(self.reference, t), proprio)  # type: ignore[arg-type]
        self._active, self._t0, self.spec = sw.to_tracker, t, incoming.spec
        if model is not None:
            apply_spec(model, incoming.spec, motor_factor)
        seg = self.reference.segments[sw.segment]
        return Event(time=t, kind=SWITCH_EVENT,
                     text=f"{sw.from_tracker} -> {sw.to_tracker} in {seg.kind} {seg.name} (frame {sw.frame})")

    def act(self, t: float, proprio: Proprio) -> tuple[np.ndarray, np.ndarray]:
        if self._next < len(self.schedule) and t >= self.schedule[self._next].time_s - 1e-9:
            raise RuntimeError(f"a hand-over to {self.schedule[self._next].to_tracker} is due at "
                               f"{self.schedule[self._next].time_s:.2f} s: call on_switch before act")
        return self.trackers[self._active].act(t - self._t0, proprio)
