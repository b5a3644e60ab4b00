"""``auto``: LOCO steps where a push carries the robot off, else the tracker in control settles.

A push that carries the centre of mass away faster than the reference's own motion needs the feet to
follow it, which settling in place cannot give; a tracker failing to follow a motion in place is
better settled (``settle``). Measured with the other two controllers in ``settle``'s docstring: the
automatic choice completed 4 of the 22 sim2real falls (settling 5, LOCO 1).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from skillmotion_runner.recovery.config import RecoveryConfig
from skillmotion_runner.recovery.controllers.loco import RecoveryController
from skillmotion_runner.recovery.controllers.settle import SettleController
from skillmotion_runner.recovery.predict import PELVIS_BODY
from skillmotion_runner.recovery.state import MeasuredState, RecoveryStatus
from skillmotion_runner.reference import RefState
from skillmotion_runner.scene import Scene
from skillmotion_runner.trackers.base import Tracker, TrackerSpec


def drift_speed(model: mujoco.MjModel, data: mujoco.MjData, reference_velocity: np.ndarray) -> float:
    """Horizontal speed (m/s) of the centre of mass beyond the reference root's: how fast the robot is being
    carried away from the motion (a push) rather than failing to follow it in place."""
    mujoco.mj_subtreeVel(model, data)
    v = data.subtree_linvel[PELVIS_BODY][:2] - np.asarray(reference_velocity, dtype=float)[:2]
    return float(np.hypot(v[0], v[1]))


class ChoosingController(RecoveryController):
    """``auto``: LOCO steps where the centre of mass is carried off faster than ``step_above_m_s`` beyond the
    reference (a push the feet must follow), else the tracker in control settles."""

    kind = "auto"

    def __init__(self, config: RecoveryConfig, loco: Tracker | None = None) -> None:
        self.config, self.loco_tracker = config, loco
        self.settle = SettleController(config)
        self.loco: RecoveryController | None = None  # made at its first choice (LOCO's policy loads then)
        self.chosen: RecoveryController = self.settle
        self.t0 = self.t = self.stable_s = 0.0

    def takeover(self, scene: Scene, data: mujoco.MjData, t: float, in_control: TrackerSpec,
                 motor_factor: np.ndarray | None = None, tracker: Tracker | None = None,
                 ref_state: RefState | None = None) -> None:
        self.drift = drift_speed(scene.model, data, np.zeros(3) if ref_state is None else ref_state.root_lin_vel)
        self.chosen = self.settle
        if self.drift > self.config.step_above_m_s:
            if self.loco is None:
                self.loco = RecoveryController(self.loco_tracker, self.config)
            self.chosen = self.loco
        self.kind = self.chosen.kind  # what the record names: the controller chosen
        self.chosen.takeover(scene, data, t, in_control, motor_factor, tracker, ref_state)
        self.tracker = self.chosen.tracker

    def takeover_facts(self) -> dict[str, Any]:
        return {"drift_m_s": round(self.drift, 3)}

    def following(self) -> RefState | None:
        return self.chosen.following()

    def describe(self, from_tracker: str) -> str:
        return self.chosen.describe(from_tracker)

    def step(self) -> RecoveryStatus:
        return self.chosen.step()

    def hand_back(self) -> MeasuredState:
        return self.chosen.hand_back()
