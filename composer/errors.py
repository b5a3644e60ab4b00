"""The composer's errors (codes SKM8xx: composition and execution)."""

from __future__ import annotations

from collections.abc import Sequence

from skillmotion_io.core.errors import SkillMotionError


class PlanningError(SkillMotionError):
    """An instruction cannot be turned into a plan the library can serve.

    ``phrase`` is the part of the instruction at fault and ``suggestions`` the nearest known labels,
    where there are any, so a caller can offer them without parsing the message.
    """

    code = "SKM801"

    def __init__(self, message: str, *, phrase: str | None = None,
                 suggestions: Sequence[str] = (), code: str | None = None) -> None:
        super().__init__(message, code=code)
        self.phrase = phrase
        self.suggestions = tuple(suggestions)


class CompositionError(SkillMotionError):
    """A plan cannot be composed from the library (unknown skill, no feasible exit, no bridge...)."""

    code = "SKM802"
