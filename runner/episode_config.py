"""How one episode is run: its seed, initial-state noise and perturbation, extra time and start state.

It sits below both the stepping core (:mod:`skillmotion_runner.stepping`, which reads it) and the episode
driver (:mod:`skillmotion_runner.execute`, which takes it), so neither imports the other for it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class EpisodeConfig:
    seed: int = 0
    joint_noise_rad: float = 0.0  # std of Gaussian noise on the initial joint positions
    extra_time_s: float = 0.0  # keep running (holding the last frame) after the reference ends
    initial_qpos: tuple[float, ...] | None = None  # start here (MuJoCo qpos) instead of the first frame
    initial_qvel: tuple[float, ...] | None = None
    perturb: str = "nominal"  # a skillmotion_runner.perturb profile, drawn per episode from ``seed``


DRAW_NOISE_RAD = 0.02  # initial joint noise of each draw, as the benchmark's repeated trials


def draw_configs(conditions: str, k: int, seed: int = 0) -> list[EpisodeConfig]:
    """``k`` seeded draws of the perturbation profile ``conditions`` (seeds ``seed`` .. ``seed + k - 1``, each
    with ``DRAW_NOISE_RAD`` of initial joint noise): how a transition or an asset is tried under conditions."""
    return [EpisodeConfig(seed=seed + j, perturb=conditions, joint_noise_rad=DRAW_NOISE_RAD) for j in range(k)]
