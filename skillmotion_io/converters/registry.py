"""The converters known to this installation, from the ``skillmotion.converters`` entry-point group.

The entry point's name is the format id and its object a
:class:`skillmotion_io.converters.base.SourceConverter` subclass. The built-in converters
are registered there by this distribution's ``pyproject.toml``, the only place that lists
them; this module imports no format. Detection tries converters in ``priority`` order
(then by format id), so a format that refines another (HDMI: BeyondMimic's arrays plus a
``meta.json``) is tried first. A format id this distribution registers is never replaced
by a plug-in's, and a plug-in that fails to load is left out; a built-in that fails to
load raises.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from skillmotion_io.converters.base import DEFAULT_PRIORITY, ENTRY_POINT_GROUP, SourceConverter
from skillmotion_io.core.errors import UsageError
from skillmotion_io.core.plugins import load_group


@cache
def _registered() -> tuple[tuple[str, type[SourceConverter]], ...]:
    found: dict[str, type[SourceConverter]] = load_group(ENTRY_POINT_GROUP)
    return tuple(sorted(found.items(), key=lambda item: (getattr(item[1], "priority", DEFAULT_PRIORITY), item[0])))


def available_converters() -> dict[str, type[SourceConverter]]:
    """Converters by format id, in detection order."""
    return dict(_registered())


def get_converter(format_id: str) -> SourceConverter:
    converters = available_converters()
    if format_id not in converters:
        known = ", ".join(sorted(converters)) or "none (is the skillmotion distribution installed?)"
        raise UsageError(f"unknown format {format_id!r}; known: {known}", field="--format")
    return converters[format_id]()


def is_companion(path: Path) -> bool:
    """Whether a registered format reads ``path`` beside a source file (a sidecar): not a source itself."""
    return any(get_converter(fid).is_companion(path) for fid in available_converters())
