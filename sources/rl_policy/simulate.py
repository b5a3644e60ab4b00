"""Rolling a policy out in MuJoCo: the body-state trajectory it produces under a command schedule.

The physics is the runner's stepping core (``skillmotion_runner.stepping.Episode``): its scene,
initial state, PD actuators, divergence limits, contact classifier and fall detector,
so a rollout is an episode of the same physics as ``skillmotion run``. This module
only records the state at the control rate and reads the command from a schedule
rather than a clip (``start_rollout`` and ``recording_of`` let the batch driver run
many rollouts together).

Simulation knows some things exactly that clips must infer: contacts come from
MuJoCo's floor contacts (confidence 1) and the floor is z = 0.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.core.errors import ConversionError, SkillMotionError, UsageError
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.records import Event
from skillmotion_runner.stepping import Episode
from skillmotion_runner.trackers.base import Proprio, Tracker
from skillmotion_sources.rl_policy.policy import PolicySource
from skillmotion_sources.rl_policy.schedule import CommandReference, CommandSchedule

JOINT_NOISE_RAD = 0.01  # std of the seeded initial joint noise: rollouts differ by seed, not by chance
# The initial state hangs 1 mm above the floor (skillmotion_runner.stepping.initial_state); the policy
# stands this long, unrecorded, so the first frame has both feet loaded (measured: one
# foot touches after 20 ms, both after 40 ms).
SETTLE_S = 0.1
SPEED_SKIP_S = 0.5  # achieved speeds skip the first 0.5 s of each moving piece: the gait starting up


@dataclass(frozen=True, eq=False)
class Recording:
    """What one rollout produced, at the control rate (frame 0 is the settled standing state)."""

    control_dt: float
    root_pos: np.ndarray  # (N, 3) world
    root_quat: np.ndarray  # (N, 4) w,x,y,z
    joint_pos: np.ndarray  # (N, J) in skillmotion_runner.g1_constants.JOINT_NAMES order
    contacts: np.ndarray  # (N, 2) left, right foot touching the floor
    fell: bool = False
    fall_time_s: float | None = None  # on the recording's clock
    fall_cause: str | None = None
    failure: str | None = None  # physics divergence or non-finite targets

    @property
    def num_frames(self) -> int:
        return int(self.root_pos.shape[0])

    @property
    def duration_s(self) -> float:
        return (self.num_frames - 1) * self.control_dt

    @property
    def ok(self) -> bool:
        return not self.fell and self.failure is None


class _Recorder:
    """The stepping core's observer for a rollout: the state after each control step past the settle."""

    def __init__(self, settle_steps: int) -> None:
        self.settle_steps = settle_steps
        self.pos: list[np.ndarray] = []
        self.quat: list[np.ndarray] = []
        self.q: list[np.ndarray] = []
        self.feet: list[np.ndarray] = []

    def record(self, proprio: Proprio, feet: np.ndarray) -> None:
        self.pos.append(proprio.root_pos)
        self.quat.append(proprio.root_quat)
        self.q.append(proprio.q)
        self.feet.append(feet)

    def step(self, ep: Episode, feet: np.ndarray) -> None:
        if ep.k >= self.settle_steps:
            self.record(ep.proprio, feet)

    def event(self, ev: Event) -> None:
        pass


def simulate(source: PolicySource, schedule: CommandSchedule, seed: int = 0, *,
             joint_noise_rad: float = JOINT_NOISE_RAD, settle_s: float = SETTLE_S) -> Recording:
    """Roll ``source``'s policy out under ``schedule`` from the default standing pose.

    The steps are the runner's stepping core (``skillmotion_runner.stepping.Episode``): same scene,
    initial state (default pose plus seeded joint noise, lowest geometry 1 mm above the
    floor), PD actuators, divergence and fall checks, so a rollout is an episode of the same
    physics. A fall or divergence ends it; what was recorded is kept and marked.
    """
    ep, recorder, reference = start_rollout(source, schedule, seed, joint_noise_rad=joint_noise_rad,
                                            settle_s=settle_s)
    policy = source.policy
    while not ep.done:
        ep.apply(*policy.act(ep.t, ep.observation))
        if ep.needs_physics:
            ep.physics()
        ep.after_physics()
    return recording_of(ep, recorder, settle_s)


def start_rollout(source: PolicySource, schedule: CommandSchedule, seed: int = 0, *,
                  joint_noise_rad: float = JOINT_NOISE_RAD, settle_s: float = SETTLE_S,
                  policy: Tracker | None = None) -> tuple[Episode, _Recorder, CommandReference]:
    """A rollout's episode at its first step, with ``policy`` (default: the source's) reset on it."""
    spec = source.spec
    if spec.kinematic:
        raise UsageError(f"{spec.name} sets the state kinematically: it is not a policy to roll out",
                         field="policy")
    dt = spec.control_dt
    settle_steps = int(round(settle_s / dt))
    reference = CommandReference(schedule, np.array(spec.default_pose), standing_height_m=1.0,
                                 offset_s=settle_steps * dt)
    recorder = _Recorder(settle_steps)
    ep = Episode(reference, spec, EpisodeConfig(seed=seed, joint_noise_rad=joint_noise_rad), observer=recorder,
                 n_steps=settle_steps + int(round(schedule.duration_s / dt)))
    reference.standing_height_m = float(ep.data.qpos[2])  # what ref_root_height terms and the fall check see
    (policy or source.policy).reset(reference, ep.observation)  # type: ignore[arg-type]  # duck-types a Reference
    if settle_steps == 0:
        recorder.record(ep.proprio, ep.contacts.classify(ep.data)[0])
    return ep, recorder, reference


def recording_of(ep: Episode, recorder: _Recorder, settle_s: float = SETTLE_S) -> Recording:
    """What a finished rollout recorded."""
    if not recorder.pos:
        raise ConversionError(f"rollout ended during the {settle_s} s settle: {ep.failure or ep.fall}")
    fall, settle = ep.fall, recorder.settle_steps * ep.dt
    return Recording(control_dt=ep.dt, root_pos=np.array(recorder.pos), root_quat=np.array(recorder.quat),
                     joint_pos=np.array(recorder.q), contacts=np.array(recorder.feet, dtype=np.float64),
                     fell=fall is not None, fall_time_s=None if fall is None else round(fall[0] - settle, 6),
                     fall_cause=None if fall is None else fall[1], failure=ep.failure)


def achieved_velocity(rec: Recording, schedule: CommandSchedule) -> dict[str, Any]:
    """Mean heading-frame velocity and yaw rate achieved per moving piece, and their time-weighted mean.

    Each piece counts after its first ``SPEED_SKIP_S`` (the gait starting up); a schedule
    with no moving piece is measured over the whole recording (its drift). Velocities
    are the root's planar steps rotated into its own heading, so sway averages out.
    """
    dt = rec.control_dt
    windows = [(a, b, p.vector) for a, b, p in schedule.moving_windows()] or [(0.0, rec.duration_s, np.zeros(3))]
    yaw = np.unwrap(rotations.yaw(rec.root_quat))
    step_v = np.diff(rec.root_pos[:, :2], axis=0) / dt
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    local = np.stack([c * step_v[:, 0] + s * step_v[:, 1], -s * step_v[:, 0] + c * step_v[:, 1]], axis=1)
    pieces: list[dict[str, Any]] = []
    for a, b, cmd in windows:
        skip = SPEED_SKIP_S if b - a > 2 * SPEED_SKIP_S and cmd.any() else 0.0
        i0, i1 = int(round((a + skip) / dt)), min(int(round(b / dt)), rec.num_frames - 1)
        if i1 <= i0:
            continue  # the rollout ended (fell) before this piece
        span = (i1 - i0) * dt
        got = [*local[i0:i1].mean(axis=0), (yaw[i1] - yaw[i0]) / span]
        pieces.append({"start_s": round(a, 6), "end_s": round(b, 6), "window_s": round(span, 6),
                       "commanded": dict(zip(("vx", "vy", "yaw_rate"), (float(x) for x in cmd))),
                       "achieved": dict(zip(("vx", "vy", "yaw_rate"), (round(float(x), 4) for x in got)))})
    total = sum(p["window_s"] for p in pieces)
    mean = {k: (round(sum(p["achieved"][k] * p["window_s"] for p in pieces) / total, 4) if total else None)
            for k in ("vx", "vy", "yaw_rate")}
    return {**mean, "window_s": round(total, 3), "pieces": pieces,
            "total_yaw_change_rad": round(float(yaw[-1] - yaw[0]), 4)}



@dataclass(frozen=True)
class RolloutRun:
    """One rollout of a batch: its schedule, seed and initial joint noise."""

    schedule: CommandSchedule
    seed: int = 0
    joint_noise_rad: float = JOINT_NOISE_RAD


def simulate_many(source: PolicySource, runs: Sequence[RolloutRun], *, settle_s: float = SETTLE_S,
                  slots: int | None = None, threads: int = 1) -> list[Recording | SkillMotionError]:
    """:func:`simulate` for many rollouts of one policy, as lockstep batches (``skillmotion_runner.batch``); in input
    order, each the recording it gets alone, or the error that rollout ended with."""
    from skillmotion_runner.batch import DEFAULT_SLOTS, run_lockstep

    def start(run: RolloutRun) -> Callable[[Tracker], tuple[Episode, Callable[[], Recording | SkillMotionError]]]:
        def go(policy: Tracker) -> tuple[Episode, Callable[[], Recording | SkillMotionError]]:
            ep, recorder, _ = start_rollout(source, run.schedule, run.seed, joint_noise_rad=run.joint_noise_rad,
                                            settle_s=settle_s, policy=policy)
            return ep, lambda: _recording_or_error(ep, recorder, settle_s)
        return go

    return run_lockstep([start(r) for r in runs], source.policy, slots=slots or DEFAULT_SLOTS, threads=threads)


def _recording_or_error(ep: Episode, recorder: _Recorder, settle_s: float) -> Recording | SkillMotionError:
    try:
        return recording_of(ep, recorder, settle_s)
    except SkillMotionError as exc:
        return exc
