"""When has the robot fallen? A condition that must persist, not a single bad frame.

Failure condition at a control step (measured with TWIST2, ../shared/trackers/twist2):
pelvis below 0.25 m; or below 0.4 m while the reference pelvis is above 0.5 m; or a
body other than the feet, shins, knees or hips touching the floor; or knee or hip
contact lasting over 0.5 s. A fall is that condition holding for 25 consecutive
control steps (0.5 s at 50 Hz); its time is the first of those steps.
"""

from __future__ import annotations

from dataclasses import dataclass

PELVIS_LOW_M = 0.25
PELVIS_LOW_WHILE_REF_UP_M = 0.4
REF_UP_M = 0.5
BRIEF_CONTACT_MAX_S = 0.5
PERSIST_STEPS = 25


@dataclass
class FallDetector:
    control_dt: float
    persist_steps: int = PERSIST_STEPS
    _run: int = 0
    _run_start: float = 0.0
    _run_cause: str = ""
    _brief_contact_s: float = 0.0

    def condition(self, pelvis_z: float, ref_pelvis_z: float, bad_contact: str | None,
                  brief_contact: str | None) -> str | None:
        self._brief_contact_s = self._brief_contact_s + self.control_dt if brief_contact else 0.0
        if pelvis_z < PELVIS_LOW_M:
            return f"pelvis at {pelvis_z:.2f} m"
        if pelvis_z < PELVIS_LOW_WHILE_REF_UP_M and ref_pelvis_z > REF_UP_M:
            return f"pelvis at {pelvis_z:.2f} m while the reference is at {ref_pelvis_z:.2f} m"
        if bad_contact:
            return f"{bad_contact} touches the floor"
        if brief_contact and self._brief_contact_s > BRIEF_CONTACT_MAX_S:
            return f"{brief_contact} on the floor for over {BRIEF_CONTACT_MAX_S} s"
        return None

    def update(self, t: float, cause: str | None) -> tuple[float, str] | None:
        """The fall's (time, cause) once the condition has held long enough, else None."""
        if cause is None:
            self._run = 0
            return None
        if self._run == 0:
            self._run_start, self._run_cause = t, cause
        self._run += 1
        return (self._run_start, self._run_cause) if self._run >= self.persist_steps else None
