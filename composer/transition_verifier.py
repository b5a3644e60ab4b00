"""Verifying candidate transitions by simulation: the interface the composer defines, others implement.

Where a candidate's successor has no execution evidence for the tracker, or the best
candidates score within a margin of each other, the composer may execute each one
briefly: the last ``lead_s`` of the predecessor, the transition and the first
``follow_s`` of the successor, with the configured tracker, and keep the first that
survives. The composer never imports a simulator: implementations register under the
entry-point group ``skillmotion.transition_verifiers`` (the runner registers ``mujoco``).
"""

from __future__ import annotations

from importlib.metadata import entry_points
from typing import Any, Protocol, runtime_checkable

from skillmotion_composer.errors import CompositionError
from skillmotion_io.model import Trajectory

ENTRY_POINT_GROUP = "skillmotion.transition_verifiers"


class Verification(Protocol):
    """What a verifier reports for one candidate (any object with these attributes)."""

    survived: bool
    mean_joint_error: float | None
    fall_time: float | None  # seconds into the short reference
    wall_s: float


class TransitionVerifier(Protocol):
    def __call__(self, reference: Trajectory, *, tracker: str, name: str) -> Verification:
        """Execute ``reference`` (a predecessor's end, a transition, a successor's start) with ``tracker``."""


@runtime_checkable
class DrawVerifier(Protocol):
    """A verifier that also runs many short references under a perturbation profile, K seeded draws each,
    as one batch (the runner's lockstep batch): what choosing a transition under declared conditions uses."""

    def draws(self, references: list[Trajectory], *, tracker: str, conditions: str, k: int
              ) -> tuple[list[int], float]:
        """For each reference, how many of its ``k`` draws of ``conditions`` it survived; and the wall time."""


def load_verifier(name: str = "mujoco") -> TransitionVerifier:
    """The registered verifier ``name`` (the runner's MuJoCo one by default)."""
    found = [ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == name]
    if not found:
        known = sorted(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP))
        raise CompositionError(f"no transition verifier {name!r} is installed (known: {', '.join(known) or 'none'})",
                               field="verify")
    factory: Any = found[0].load()
    return factory()
