"""Routed episodes: one episode whose tracker changes at a routed composition's switches.

A composed asset whose segments name several trackers runs on a :class:`RoutedTracker`
(``skillmotion_runner.routing``); between control steps the episode hands over at each switch
(:func:`hand_over`), each switch an event. This is the whole of a routed episode, so routing needs
nothing of recovery; a supervisor that also watches for falls (``skillmotion_runner.recovery.supervise``)
drives the same hand-overs and adds its part to the same :class:`Supervised` result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.episode_metrics import EpisodeMetrics
from skillmotion_runner.execute import DEFAULT_EPISODE, advance
from skillmotion_runner.logs.base import EpisodeLogger
from skillmotion_runner.records import EpisodeRecord, Event
from skillmotion_runner.reference import Reference
from skillmotion_runner.routing import RoutedTracker, private_scene
from skillmotion_runner.stepping import Episode
from skillmotion_runner.trackers.base import Tracker


@dataclass(frozen=True, kw_only=True)
class Supervised:
    """An episode's record and what its driver adds to it: the routing (:func:`run_routed`, or a
    supervisor's) and the recovery (``skillmotion_runner.recovery.supervise``)."""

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


def run_routed(reference: Reference, tracker: Tracker, config: EpisodeConfig = DEFAULT_EPISODE,
               loggers: tuple[EpisodeLogger, ...] = ()) -> Supervised:
    """One episode of ``reference``, routed when ``tracker`` is a ``RoutedTracker`` (on a private copy of the
    scene, whose physics each hand-over switches); another tracker runs it plainly. The record names the
    tracker the episode started with."""
    routed = tracker if isinstance(tracker, RoutedTracker) else None
    scene = private_scene(tracker.spec) if routed is not None else None
    metrics = EpisodeMetrics(reference, loggers)
    ep = Episode(reference, tracker.spec, config, observer=metrics, scene=scene)
    metrics.open(ep)
    tracker.reset(reference, ep.observation)
    while not ep.done:
        if routed is not None:
            hand_over(ep, routed, ep.k)
        advance(ep, tracker)
    record = metrics.finish(ep, tracker=routed.initial if routed is not None else None)
    return Supervised(record=record, routing=routing_summary(routed, reference, ep.dt) if routed else None)


def hand_over(ep: Episode, routed: RoutedTracker, step: int) -> None:
    """Before the control step ``step`` of ``routed``'s reference: the switch due then, if any (the incoming
    tracker's physics and decimation from now on, its event on the episode's clock)."""
    ev = routed.on_switch(step, ep.observation, ep.model, ep.perturb.motor_factor)
    if ev is not None:
        ep.spec = routed.spec  # the incoming tracker's decimation
        ep.emit(ev if abs(ev.time - ep.t) < 1e-9 else Event(time=ep.t, kind=ev.kind, text=ev.text))


def routing_summary(routed: RoutedTracker, reference: Reference, dt: float) -> dict[str, Any]:
    """Which tracker the table names for each segment, which ran in it (a hand-over inside a transition:
    both), and the switches."""
    ran = []
    for s in reference.segments:
        first, last = int(np.ceil(s.start_frame / reference.fps / dt - 1e-9)), int((s.end_frame - 1) / reference.fps / dt)
        ran.append(sorted({routed.spec_at(k).name for k in range(first, max(first, last) + 1)}))
    return {"segment_trackers": list(routed.per_segment), "ran": ran,
            "switches": [sw.to_dict() for sw in routed.schedule]}
