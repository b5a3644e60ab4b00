"""Execute a reference with a tracker in MuJoCo: one episode, measured and logged.

The loop is: the tracker turns proprioception and the reference into PD targets;
MuJoCo's actuators apply the PD law for ``decimation`` physics steps; the state is
read back, checked for divergence and falls, and handed to the loggers. The steps
themselves are the stepping core's (``skillmotion_runner.stepping.Episode``), what is added up is
``skillmotion_runner.episode_metrics``' and the settings are ``skillmotion_runner.episode_config``'s, so an episode run here and
one run in a batch (``skillmotion_runner.batch``) are the same episode. NaN or diverging physics ends the episode
as a failure with its reason, never an exception.
"""

from __future__ import annotations

from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.episode_metrics import SEAM_KINDS, EpisodeMetrics
from skillmotion_runner.logs.base import EpisodeLogger
from skillmotion_runner.records import EpisodeRecord
from skillmotion_runner.reference import Reference
from skillmotion_runner.stepping import (
    DIVERGENCE_WARNINGS,
    INITIAL_CLEARANCE_M,
    MAX_JOINT_SPEED,
    WARNING_INDEX,
    ContactClassifier,
    Episode,
    initial_state,
    proprio_of,
)
from skillmotion_runner.trackers.base import Tracker

DEFAULT_EPISODE = EpisodeConfig()  # seed 0, no noise, nominal physics


def start_episode(reference: Reference, tracker: Tracker, config: EpisodeConfig,
                  loggers: tuple[EpisodeLogger, ...] = ()) -> tuple[Episode, EpisodeMetrics]:
    """An episode at its first step, its loggers open and ``tracker`` reset on it."""
    metrics = EpisodeMetrics(reference, loggers)
    ep = Episode(reference, tracker.spec, config, observer=metrics)
    metrics.open(ep)
    tracker.reset(reference, ep.observation)  # perturbation hook: what the tracker observes
    return ep, metrics


def advance(ep: Episode, tracker: Tracker) -> None:
    """One control step of one episode: policy, PD targets, physics, judgement."""
    ep.apply(*tracker.act(ep.t, ep.observation))  # perturbation hook: what the tracker observes
    if ep.needs_physics:
        ep.physics()
    ep.after_physics()


def run_episode(reference: Reference, tracker: Tracker, config: EpisodeConfig = DEFAULT_EPISODE,
                loggers: tuple[EpisodeLogger, ...] = ()) -> EpisodeRecord:
    """Run ``tracker`` on ``reference`` until the reference (plus ``extra_time_s``) ends, it falls or fails."""
    ep, metrics = start_episode(reference, tracker, config, loggers)
    while not ep.done:
        advance(ep, tracker)
    return metrics.finish(ep)


__all__ = ["DIVERGENCE_WARNINGS", "INITIAL_CLEARANCE_M", "MAX_JOINT_SPEED", "SEAM_KINDS", "WARNING_INDEX",
           "ContactClassifier", "EpisodeConfig", "advance", "initial_state", "proprio_of", "run_episode",
           "start_episode"]
