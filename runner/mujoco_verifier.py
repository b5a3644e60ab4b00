"""The composer's transition verifier, implemented with the runner (``skillmotion_composer.transition_verifier``).

The runner implements the composer's protocol structurally and imports nothing from the
composer: it is registered as the entry point ``mujoco`` of ``skillmotion.transition_verifiers``.

A short reference (the predecessor's end, the transition, the successor's start) is
executed from rest at its first frame with the tracker; the candidate survives when the
episode ends without a fall. Starting ``lead_s`` before the splice lets the tracker
settle into the predecessor as it would be during the real sequence.
"""

from __future__ import annotations

from dataclasses import dataclass

from skillmotion_io.model import Trajectory
from skillmotion_runner.episode_config import EpisodeConfig, draw_configs
from skillmotion_runner.execute import run_episode
from skillmotion_runner.jobs import tracker_for
from skillmotion_runner.reference import Reference


@dataclass(frozen=True)
class TransitionRun:
    """What ``skillmotion_composer.transition_verifier.Verification`` reads."""

    survived: bool
    mean_joint_error: float | None
    fall_time: float | None
    wall_s: float


class MujocoTransitionVerifier:
    """``TransitionVerifier``: one episode in MuJoCo per candidate."""

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed

    def draws(self, references: list[Trajectory], *, tracker: str, conditions: str, k: int
              ) -> tuple[list[int], float]:
        """``skillmotion_composer.transition_verifier.DrawVerifier``: every reference under ``k`` draws of the perturbation profile
        ``conditions`` (seeds ``seed`` .. ``seed + k - 1``, 0.02 rad initial joint noise), all in one lockstep
        batch; per reference the draws survived, and the batch's wall time."""
        import time

        from skillmotion_runner.batch import EpisodeJob, run_episodes

        started = time.perf_counter()
        configs = draw_configs(conditions, k, self.seed)
        jobs = [EpisodeJob(Reference(ref, f"verify {i} draw {j}"), config)
                for i, ref in enumerate(references) for j, config in enumerate(configs)]
        recs = run_episodes(jobs, tracker_for(tracker))
        return [sum(bool(r.success) for r in recs[i * k:(i + 1) * k]) for i in range(len(references))], \
            time.perf_counter() - started

    def __call__(self, reference: Trajectory, *, tracker: str, name: str) -> TransitionRun:
        rec = run_episode(Reference(reference, name), tracker_for(tracker), EpisodeConfig(seed=self.seed))
        mean = rec.mean_joint_error if rec.mean_joint_error == rec.mean_joint_error else None
        return TransitionRun(survived=bool(rec.success), mean_joint_error=mean, fall_time=rec.fall_time,
                             wall_s=rec.wall_s)
