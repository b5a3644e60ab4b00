"""Format versions and the compatibility rule of spec/VERSIONING.md."""

from __future__ import annotations

import re
from dataclasses import dataclass

FORMAT_VERSION = "0.2"
LIBRARY_VERSION = "0.1.0"  # the version of this implementation (tool_version in evidence)

_VERSION_RE = re.compile(r"^(0|[1-9][0-9]*)\.(0|[1-9][0-9]*)$")


@dataclass(frozen=True, order=True)
class FormatVersion:
    major: int
    minor: int

    @classmethod
    def parse(cls, text: object) -> FormatVersion | None:
        """The version, or None when ``text`` is not MAJOR.MINOR."""
        if not isinstance(text, str):
            return None
        m = _VERSION_RE.match(text)
        return cls(int(m.group(1)), int(m.group(2))) if m else None

    def __str__(self) -> str:
        return f"{self.major}.{self.minor}"


def _current() -> FormatVersion:
    parsed = FormatVersion.parse(FORMAT_VERSION)
    assert parsed is not None
    return parsed


CURRENT: FormatVersion = _current()


def compatibility(version: FormatVersion) -> str:
    """'same', 'older-minor', 'newer-minor' or 'unsupported-major' relative to this reader."""
    if version.major != CURRENT.major:
        return "unsupported-major"
    if version.minor > CURRENT.minor:
        return "newer-minor"
    if version.minor < CURRENT.minor:
        return "older-minor"
    return "same"
