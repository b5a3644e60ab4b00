"""Policy-free trackers: ``pd`` (joint PD toward the reference) and ``kinematic`` (no dynamics).

``pd`` is the baseline that shows why learned trackers matter: with the same gains
and limits as TWIST2 but no balance, it falls on almost anything that moves.
``kinematic`` replays the reference exactly, for geometry checks and previews.
"""

from __future__ import annotations

import numpy as np

from skillmotion_runner.reference import Reference
from skillmotion_runner.trackers.base import Proprio, Tracker, TrackerSpec
from skillmotion_runner.trackers.twist2 import TWIST2_SPEC


class PdTracker(Tracker):
    def __init__(self) -> None:
        self.spec = TrackerSpec(
            name="pd", description="joint PD toward the reference, no policy (TWIST2's gains and limits)",
            control_dt=TWIST2_SPEC.control_dt, decimation=TWIST2_SPEC.decimation, kp=TWIST2_SPEC.kp,
            kd=TWIST2_SPEC.kd, effort_limit=TWIST2_SPEC.effort_limit, default_pose=TWIST2_SPEC.default_pose)
        self.reference: Reference | None = None

    def reset(self, reference: Reference, proprio: Proprio) -> None:
        self.reference = reference

    def act(self, t: float, proprio: Proprio) -> tuple[np.ndarray, np.ndarray]:
        assert self.reference is not None
        return self.reference.at(t + self.spec.control_dt).joint_pos, np.zeros_like(proprio.q)


class KinematicTracker(PdTracker):
    def __init__(self) -> None:
        super().__init__()
        self.spec = TrackerSpec(
            name="kinematic", description="sets the robot's state from the reference; no dynamics",
            control_dt=0.02, decimation=1, kp=self.spec.kp, kd=self.spec.kd, effort_limit=self.spec.effort_limit,
            default_pose=self.spec.default_pose, kinematic=True)
