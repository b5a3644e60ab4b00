"""The composer's errors (codes SKM8xx: composition and execution)."""

from __future__ import annotations

from skillmotion_io.errors import SkillMotionError


class CompositionError(SkillMotionError):
    """A plan cannot be composed from the library (unknown skill, no feasible exit, no bridge...)."""

    code = "SKM802"
