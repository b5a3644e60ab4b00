"""The tracker interface (the CHOREO paper's Eq. 8): reference adapter, observation adapter, policy, PD.

A tracker declares its physics and PD conventions in a ``TrackerSpec``; at each
control step it receives the robot's proprioception and the reference (through
``Reference.at``) and returns PD position targets. Original skills, seams and
bridges all go through this same interface.
"""

from __future__ import annotations

import abc
import copy
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from skillmotion_runner.reference import Reference
from skillmotion_runner.scene import SceneConfig


@dataclass(frozen=True, kw_only=True)
class TrackerSpec:
    """Everything about a tracker that is not its policy weights."""

    name: str
    description: str
    control_dt: float
    decimation: int  # physics steps per control step
    kp: tuple[float, ...]
    kd: tuple[float, ...]
    effort_limit: tuple[float, ...]
    default_pose: tuple[float, ...]
    kinematic: bool = False  # sets the state from the reference instead of simulating
    armature: tuple[float, ...] | None = None  # None: the training values in g1_constants.ARMATURE
    version: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def physics_dt(self) -> float:
        return self.control_dt / self.decimation

    def scene_config(self) -> SceneConfig:
        base = SceneConfig(physics_dt=self.physics_dt, kp=self.kp, kd=self.kd, effort_limit=self.effort_limit)
        return base if self.armature is None else replace(base, armature=self.armature)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "version": self.version, "control_rate_hz": round(1 / self.control_dt, 6),
                "physics_dt": self.physics_dt, "decimation": self.decimation, **self.extra}


@dataclass(frozen=True, eq=False)
class Proprio:
    """What the robot's sensors report after a control step (world frame unless noted)."""

    q: np.ndarray
    qd: np.ndarray
    root_pos: np.ndarray
    root_quat: np.ndarray  # w,x,y,z
    root_lin_vel: np.ndarray  # world
    root_ang_vel_body: np.ndarray  # pelvis frame (the IMU)
    torso_quat: np.ndarray  # w,x,y,z world orientation of torso_link (some trackers anchor on it)


class Tracker(abc.ABC):
    spec: TrackerSpec

    @abc.abstractmethod
    def reset(self, reference: Reference, proprio: Proprio) -> None:
        """Start an episode on ``reference`` (history buffers, last action, phase...)."""

    @abc.abstractmethod
    def act(self, t: float, proprio: Proprio) -> tuple[np.ndarray, np.ndarray]:
        """PD targets (J,) and the raw action (J,) for the control step starting at time ``t``."""

    def fork(self) -> Tracker:
        """Another tracker of the same kind sharing this one's policy (its weights, its session), for one
        more episode in flight at the same time; ``reset`` gives it its own per-episode state."""
        return copy.copy(self)

    def clone(self) -> Tracker:
        """A fork that also carries this one's per-episode state (history, last action, step count, nested
        trackers): what a look-ahead (``skillmotion_runner.recovery.predict.look_ahead``) rolls forward without
        disturbing the original. The policy itself stays shared; arrays, buffers and containers are copied."""
        twin = copy.copy(self)
        for name, value in vars(self).items():
            setattr(twin, name, _cloned(value))
        return twin


def _cloned(value: Any) -> Any:
    """``value`` as a clone's own: trackers cloned, arrays and buffers copied, anything else shared."""
    if isinstance(value, Tracker):
        return value.clone()
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, deque):
        return deque((_cloned(v) for v in value), maxlen=value.maxlen)
    if isinstance(value, list):
        return [_cloned(v) for v in value]
    if isinstance(value, dict):
        return {k: _cloned(v) for k, v in value.items()}
    return value


PolicyInput = tuple[np.ndarray, dict[str, np.ndarray]]
"""One episode's policy input: the observation (D,) and any further named inputs (e.g. a step counter)."""


class PolicyTracker(Tracker):
    """A tracker whose step is observation -> policy -> PD targets, split so that a batch driver can run
    the policy once for many episodes (``skillmotion_runner.batch``): ``act`` is ``finish(policy(*observe(...)))``."""

    policy: Any  # callable (obs, **extra) -> action; OnnxPolicy also has ``batched`` and ``run_batch``

    @abc.abstractmethod
    def observe(self, t: float, proprio: Proprio) -> PolicyInput:
        """The policy's input for the control step starting at ``t`` (state it needs to finish is kept)."""

    @abc.abstractmethod
    def finish(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """PD targets (J,) and the raw action from the policy's ``action`` for the step ``observe`` began."""

    def act(self, t: float, proprio: Proprio) -> tuple[np.ndarray, np.ndarray]:
        obs, extra = self.observe(t, proprio)
        return self.finish(self.policy(obs, **extra))
