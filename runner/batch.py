"""Batched lockstep execution: N episodes advance together in one process, one control step at a time.

Per control step the tracker's policy runs once for all N (the ONNX batch dimension;
a policy exported with batch 1 runs once per episode, and the result says so), and
the N physics steps run on a pool of threads: ``mj_step`` releases the GIL, so two
threads use two cores. Observations are built per episode. Episodes end on their own
(ragged lengths, falls, failures) and a finished slot takes the next job, so the batch
stays full until the jobs run out.

Each episode is a ``skillmotion_runner.stepping.Episode`` advanced through the same ``apply`` /
``physics`` / ``after_physics`` calls as ``run_episode``, with its own copy of the
tracker (``Tracker.fork``: own history, shared weights), own MjData and own random
generator, so the same seed gives the same record as a single-episode run, bit for bit
(``tests/test_batch.py``); only a record's ``wall_s`` differs: an episode's time in flight, shared
with the batch's others.

Physics alternatives measured (``skillmotion bench speed``, 16 G1 models on 2 cores):
``mujoco.rollout`` with a persistent 2-thread pool steps as fast as two Python threads,
but it hands back states only, so the contacts, actuator forces and body poses of the
last physics step (what the record and the fall check read) would have to be recomputed
and would differ; threads over the episodes' own MjData keep every number unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import numpy as np

from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.execute import start_episode
from skillmotion_runner.logs.base import EpisodeLogger
from skillmotion_runner.records import EpisodeRecord
from skillmotion_runner.reference import Reference
from skillmotion_runner.stepping import Episode
from skillmotion_runner.trackers.base import PolicyInput, PolicyTracker, Tracker

R = TypeVar("R")
DEFAULT_SLOTS = 16  # episodes in flight per process: where one TWIST2 ONNX call per step costs least per episode
PER_EPISODE_NOTE = "policy exported with batch size 1: run once per episode"


@dataclass
class BatchStats:
    """How a batch ran: control steps, policy calls, and whether the policy was batched."""

    control_steps: int = 0  # lockstep iterations
    episode_steps: int = 0  # control steps summed over episodes
    policy_calls: int = 0
    notes: list[str] = field(default_factory=list)


Start = Callable[[Tracker], tuple[Episode, Callable[[], R]]]
"""Starts one job on a forked tracker: its episode (tracker reset on it) and what to call when it ends."""


class PhysicsPool:
    """Steps many episodes' physics: in this thread, or split across ``threads`` threads."""

    def __init__(self, threads: int = 1) -> None:
        self.threads = max(1, threads)
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None

    def step(self, episodes: Sequence[Episode]) -> None:
        if self._pool is None or len(episodes) < 2:
            for ep in episodes:
                ep.physics()
            return
        n = min(self.threads, len(episodes))
        list(self._pool.map(_step_all, [episodes[i::n] for i in range(n)]))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()

    def __enter__(self) -> PhysicsPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _step_all(episodes: Sequence[Episode]) -> None:
    for ep in episodes:
        ep.physics()


def policy_batch(policy: Any, inputs: Sequence[PolicyInput], stats: BatchStats | None = None) -> list[np.ndarray]:
    """The policy's actions for many episodes' inputs: one call when it is batched, else one per input."""
    if not inputs:
        return []
    if getattr(policy, "batched", False) and len(inputs) > 1:
        obs = np.stack([o for o, _ in inputs])
        extra = {k: np.concatenate([e[k] for _, e in inputs]) for k in inputs[0][1]}
        if stats is not None:
            stats.policy_calls += 1
        return list(policy.run_batch(obs, **extra))
    if stats is not None:
        stats.policy_calls += len(inputs)
        if len(inputs) > 1 and PER_EPISODE_NOTE not in stats.notes:
            stats.notes.append(PER_EPISODE_NOTE)
    return [policy(o, **e) for o, e in inputs]


@dataclass
class _Lane(Generic[R]):
    index: int
    episode: Episode
    tracker: Tracker
    finish: Callable[[], R]


def run_lockstep(starts: Sequence[Start[R]], tracker: Tracker, *, slots: int = DEFAULT_SLOTS, threads: int = 1,
                 on_done: Callable[[int, R], None] | None = None, stats: BatchStats | None = None) -> list[R]:
    """Run the jobs ``starts`` with ``tracker`` (one policy), at most ``slots`` at a time; results in input order."""
    stats = stats if stats is not None else BatchStats()
    results: list[Any] = [None] * len(starts)
    pending = iter(enumerate(starts))
    spare = [tracker.fork() for _ in range(min(slots, len(starts)))]

    def next_lane() -> _Lane[R] | None:
        for i, start in pending:
            tr = spare.pop()
            ep, finish = start(tr)
            if ep.done:  # nothing to run (a zero-length reference)
                _finish(_Lane(i, ep, tr, finish))
                continue
            return _Lane(i, ep, tr, finish)
        return None

    def _finish(lane: _Lane[R]) -> None:
        results[lane.index] = out = lane.finish()
        spare.append(lane.tracker)
        if on_done is not None:
            on_done(lane.index, out)

    lanes = [lane for lane in (next_lane() for _ in range(len(spare))) if lane is not None]
    with PhysicsPool(threads) as physics:
        while lanes:
            _control_step(lanes, stats)
            physics.step([lane.episode for lane in lanes if lane.episode.needs_physics])
            kept = []
            for lane in lanes:
                lane.episode.after_physics()
                stats.episode_steps += 1
                if lane.episode.done:
                    _finish(lane)
                    new = next_lane()
                    if new is not None:
                        kept.append(new)
                else:
                    kept.append(lane)
            lanes = kept
            stats.control_steps += 1
    return results


def _control_step(lanes: Sequence[_Lane[Any]], stats: BatchStats) -> None:
    """Policy for every lane (batched where it has one) and the PD targets applied."""
    with_policy = [(lane, lane.tracker) for lane in lanes if isinstance(lane.tracker, PolicyTracker)]
    inputs = [tracker.observe(lane.episode.t, lane.episode.observation) for lane, tracker in with_policy]
    policy = with_policy[0][1].policy if with_policy else None
    for (lane, tracker), action in zip(with_policy, policy_batch(policy, inputs, stats)):
        lane.episode.apply(*tracker.finish(action))
    for lane in lanes:
        if not isinstance(lane.tracker, PolicyTracker):
            lane.episode.apply(*lane.tracker.act(lane.episode.t, lane.episode.observation))


@dataclass(frozen=True)
class EpisodeJob:
    """One episode for ``run_episodes``: a reference, its configuration and loggers (or what makes them when
    the episode starts, so that a long list of jobs does not hold every log file open at once)."""

    reference: Reference
    config: EpisodeConfig = EpisodeConfig()
    loggers: tuple[EpisodeLogger, ...] = ()
    make_loggers: Callable[[], tuple[EpisodeLogger, ...]] | None = None


def episode_start(job: EpisodeJob) -> Start[EpisodeRecord]:
    def start(tracker: Tracker) -> tuple[Episode, Callable[[], EpisodeRecord]]:
        loggers = job.loggers if job.make_loggers is None else job.make_loggers()
        ep, metrics = start_episode(job.reference, tracker, job.config, loggers)
        return ep, lambda: metrics.finish(ep)

    return start


def run_episodes(jobs: Iterable[EpisodeJob], tracker: Tracker, *, slots: int = DEFAULT_SLOTS, threads: int = 1,
                 on_done: Callable[[int, EpisodeRecord], None] | None = None,
                 stats: BatchStats | None = None) -> list[EpisodeRecord]:
    """``run_episode`` for many jobs with one tracker, in lockstep batches; records in input order."""
    return run_lockstep([episode_start(j) for j in jobs], tracker, slots=slots, threads=threads, on_done=on_done,
                        stats=stats)
