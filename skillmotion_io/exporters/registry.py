"""The exporters known to this installation, from the ``skillmotion.exporters`` entry-point group.

The entry point's name is the format id and its object a
:class:`skillmotion_io.exporters.base.MotionExporter` subclass. The built-in exporters are
registered there by this distribution's ``pyproject.toml``, the only place that lists them;
this module imports no format. A format id this distribution registers is never replaced by
a plug-in's, and a plug-in that fails to load is left out; a built-in that fails to load
raises (as :mod:`skillmotion_io.converters.registry` treats converters).
"""

from __future__ import annotations

from functools import cache

from skillmotion_io.core.errors import UsageError
from skillmotion_io.core.plugins import load_group
from skillmotion_io.exporters.base import ENTRY_POINT_GROUP, MotionExporter


@cache
def available_exporters() -> dict[str, type[MotionExporter]]:
    """Exporters by format id, sorted: this distribution's first, then plug-ins' under other ids."""
    return dict(sorted(load_group(ENTRY_POINT_GROUP, MotionExporter).items()))


def get_exporter(format_id: str) -> MotionExporter:
    exporters = available_exporters()
    if format_id not in exporters:
        known = ", ".join(exporters) or "none (is the skillmotion distribution installed?)"
        raise UsageError(f"unknown export format {format_id!r}; known: {known}", field="--format")
    return exporters[format_id]()
