"""When has the robot fallen? A condition that must persist, not a single bad frame.

Failure condition at a control step (the one TWIST2 was measured against: under it,
TWIST2 survives all 10 TWIST2 example walks, 8 of 8 GMT clips and 49-50 of 52 ASAP clips):
pelvis below 0.25 m; or below 0.4 m while the reference pelvis is above 0.5 m; or a
body other than the feet, shins, knees or hips touching the floor; or knee or hip
contact lasting over 0.5 s. A fall is that condition holding for 25 consecutive
control steps (0.5 s at 50 Hz); its time is the first of those steps.

Ground skills (getting up, crawling, kneeling, lying down) put hands, knees or the
pelvis on the floor in the reference itself, so both rules are relative to it: a
contact counts only for a collision geom the reference keeps more than 5 cm above the
floor at that instant, and the 0.25 m pelvis limit drops to 0.2 m under the reference
pelvis where the reference is below 0.45 m. On 31 real standing, walking, dancing and
squatting clips (twist2, gmt, asap) TWIST2 and pd episodes end exactly as they did
under the absolute rules. On the two holosoma clips that put hands on the floor,
TWIST2 on the crawl now falls at 5.36 s, its pelvis 0.21 m under the reference's
(before: 5.04 s, a hand on the floor where the reference's is), and pd on the box
lift at 0.82 s (before: 0.30 s, a hand on the floor where the reference's is).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

PELVIS_LOW_M = 0.25
PELVIS_LOW_WHILE_REF_UP_M = 0.4
REF_UP_M = 0.5
BRIEF_CONTACT_MAX_S = 0.5
PERSIST_STEPS = 25
PELVIS_BELOW_REF_M = 0.2
"""How far under a low reference pelvis the robot's may be: the margin PELVIS_LOW_M already gave a
0.45 m crouch, so the absolute limit is unchanged for any reference pelvis at 0.45 m or higher."""
REF_FLOOR_TOLERANCE_M = 0.05
"""A collision geom whose reference reaches this close to the floor (or below it) is on the floor in the
reference, and its contact is no fall. Not 0: while a reference hand is on the floor the wrist capsule
beside it is 3.5-8 cm up, and TWIST2 following the holosoma crawl touched the floor with it at those
heights; a few cm also covers what ground levelling leaves (it fits the floor to the feet)."""

RefLowZ = Callable[[], Mapping[str, float]]  # each geom's lowest reference height now (by name), asked when needed


class Touch(NamedTuple):
    """A collision geom on the floor, and its body (what a fall's cause names)."""

    body: str
    geom: str


def pelvis_limit_m(ref_pelvis_z: float) -> float:
    """Below this height the pelvis is down, whatever the contacts (relative to a low reference)."""
    return min(PELVIS_LOW_M, ref_pelvis_z - PELVIS_BELOW_REF_M)


def off_reference(touches: Sequence[Touch], ref_low_z: Mapping[str, float]) -> list[Touch]:
    """The touches whose geom the reference does not put on the floor (geoms it does not know included)."""
    return [t for t in touches if ref_low_z.get(t.geom, float("inf")) > REF_FLOOR_TOLERANCE_M]


@dataclass
class Persistence:
    """A cause that must hold for ``steps`` consecutive control steps before it counts; the run
    remembers when and why it began, so a fall (or a prediction) is dated to its onset."""

    steps: int
    count: int = 0
    start: float = 0.0
    cause: str = ""

    def update(self, t: float, cause: str | None) -> tuple[float, str] | None:
        """(onset time, cause) once ``cause`` has held ``steps`` steps in a row (every step after, too)."""
        if cause is None:
            self.count = 0
            return None
        if self.count == 0:
            self.start, self.cause = t, cause
        self.count += 1
        return (self.start, self.cause) if self.count >= self.steps else None


@dataclass
class FallDetector:
    control_dt: float
    persist_steps: int = PERSIST_STEPS
    _brief_contact_s: float = 0.0
    _persist: Persistence = field(init=False)

    def __post_init__(self) -> None:
        self._persist = Persistence(self.persist_steps)

    def condition(self, pelvis_z: float, ref_pelvis_z: float, bad_contact: Sequence[Touch] = (),
                  brief_contact: Sequence[Touch] = (), ref_low_z: RefLowZ | None = None) -> str | None:
        """Why the robot is down at this step, or None.

        ``bad_contact`` and ``brief_contact`` are the geoms on the floor of bodies that may never be
        there and that may be there briefly; with ``ref_low_z`` those the reference also puts on
        the floor do not count (without it, every contact does).
        """
        if ref_low_z is not None and (bad_contact or brief_contact):
            low = ref_low_z()
            bad_contact, brief_contact = off_reference(bad_contact, low), off_reference(brief_contact, low)
        self._brief_contact_s = self._brief_contact_s + self.control_dt if brief_contact else 0.0
        limit = pelvis_limit_m(ref_pelvis_z)
        if pelvis_z < limit:
            return f"pelvis at {pelvis_z:.2f} m" + ("" if limit == PELVIS_LOW_M else
                                                    f" while the reference is at {ref_pelvis_z:.2f} m")
        if pelvis_z < PELVIS_LOW_WHILE_REF_UP_M and ref_pelvis_z > REF_UP_M:
            return f"pelvis at {pelvis_z:.2f} m while the reference is at {ref_pelvis_z:.2f} m"
        if bad_contact:
            return f"{bad_contact[0].body} touches the floor"
        if brief_contact and self._brief_contact_s > BRIEF_CONTACT_MAX_S:
            return f"{brief_contact[0].body} on the floor for over {BRIEF_CONTACT_MAX_S} s"
        return None

    def update(self, t: float, cause: str | None) -> tuple[float, str] | None:
        """The fall's (time, cause) once the condition has held long enough, else None."""
        return self._persist.update(t, cause)
