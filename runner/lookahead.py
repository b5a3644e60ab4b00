"""Look-ahead: before recovery takes the robot, simulate the tracker going on, on the nominal model.

The fall predictor (``skillmotion_runner.fall_predict``) reads signs of one instant against the reference.
A deep squat the robot is late out of, or a lean it corrects a moment later, looks like the start
of a fall, and a takeover there can turn a run the tracker would have finished into a fall: the
settle reference pulls a robot out of a crouch toward a stand. The look-ahead
confirms a prediction by a rollout instead. From the robot's measured state, a clone of the tracker
in control (``Tracker.clone``: its history and last action too) follows the episode's own reference
for ``horizon_s`` on the *nominal* model of the tracker's spec. It never uses the episode's drawn
dynamics, action delay, noise or future pushes, which a real robot would not know either. The
takeover goes ahead only if the reference-relative fall condition of ``skillmotion_runner.falls`` arises in the
rollout within the horizon. While a prediction holds and the rollout says the robot stays up, the
look-ahead is run again every ``every_s``. A routed tracker's switches are not rolled out: the
tracker active at the prediction goes on alone.

A rollout is one short episode of the stepping core (``skillmotion_runner.stepping.Episode``) started from the
measured state, so it costs ``horizon_s`` of simulated time, and it runs only while a prediction holds.
On the nominal profile it reproduces the episode it was cloned from to the bit (tests/test_lookahead.py).

Measured, and off by default (``horizon_s`` 0), because under the sim2real profile it does not tell the
falls from the false alarms. With ``python bench/studies/recovery_trial.py --records
bench/out/long_horizon_sim2real_x3/records.jsonl --controllers tracker --lookahead '{"horizon_s": 1.0}'``,
and the 0.4 s settle then in force:

* on the 22 falls of plain CHOREO (``--falls 22 --completed 0``), none was saved, against 5 without the
  look-ahead. The early warnings that settling catches are the very ones whose nominal rollout stays up:
  the drawn robot is weaker than the model. The takeover came later, and was too late;
* on the 4 completed episodes that recovery lost in that arm's run (``--only`` with their ``TASK:SEED``), the
  rollout fell in 3 of them as well, so 3 were still lost.

A rollout that also applied the robot's one-step action delay saved 1 of the 5 saved falls and lost 2 of
the 4. It was tried on those 9 episodes only and is not kept. A single rollout near a fall is as
chaotic as the fall: settle times of 0.25 and 0.8 s instead of 0.4 changed which of the same 9 episodes
completed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any, cast

import mujoco

from skillmotion_runner.config_fields import convert_fields
from skillmotion_runner.execute import EpisodeConfig, advance
from skillmotion_runner.phases import Offset
from skillmotion_runner.reference import Reference
from skillmotion_runner.routing import ShiftedReference
from skillmotion_runner.scene import build_scene
from skillmotion_runner.stepping import Episode
from skillmotion_runner.trackers.base import Tracker, TrackerSpec


@dataclass(frozen=True, kw_only=True)
class LookaheadConfig:
    """The rollout that confirms a predicted fall (module docstring); ``horizon_s`` 0 turns it off."""

    horizon_s: float = 0.0
    every_s: float = 0.1  # while a prediction holds and the last rollout stayed up, roll out again this often

    def __post_init__(self) -> None:
        if self.horizon_s < 0 or self.every_s <= 0:
            raise ValueError("look-ahead config: 'horizon_s' must be at least 0 and 'every_s' above 0")

    @property
    def enabled(self) -> bool:
        return self.horizon_s > 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> LookaheadConfig:
        return cls(**convert_fields(doc, dict.fromkeys(cls.__dataclass_fields__, float), "look-ahead config"))


NO_LOOKAHEAD = LookaheadConfig()


@dataclass(frozen=True)
class Outlook:
    """A rollout's verdict: whether the fall condition arose, when (episode time) and why."""

    falls: bool
    time: float | None = None
    cause: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def look_ahead(spec: TrackerSpec, data: mujoco.MjData, tracker: Tracker, reference: Reference, t: float,
               horizon_s: float) -> Outlook:
    """Roll a clone of ``tracker`` forward from ``data``'s state at episode time ``t`` on ``reference`` (episode
    clock) for ``horizon_s``: one episode of the stepping core on the nominal model of ``spec``, judged
    by its fall condition each step. ``tracker`` and ``data`` are left untouched."""
    config = EpisodeConfig(initial_qpos=tuple(map(float, data.qpos)), initial_qvel=tuple(map(float, data.qvel)))
    ep = Episode(cast(Reference, ShiftedReference(reference, t)), spec, config, scene=build_scene(spec.scene_config()),
                 n_steps=int(round(horizon_s / spec.control_dt)))
    ep.data.ctrl[:], ep.data.qacc_warmstart[:] = data.ctrl, data.qacc_warmstart
    driver = Offset(tracker.clone(), -t)
    while not ep.done:
        advance(ep, driver)
        if ep.fall_condition is not None:
            return Outlook(True, t + ep.t, ep.fall_condition)
    if ep.failure is not None:
        return Outlook(True, t + ep.t, ep.failure)
    return Outlook(False)
