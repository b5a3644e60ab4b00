"""The exporters known to this installation, from the ``skillmotion.exporters`` entry-point group.

The entry point's name is the format id and its object a
:class:`skillmotion_io.exporters.base.MotionExporter` subclass. The built-in exporters are
registered there by this distribution's ``pyproject.toml``; :data:`BUILTIN` names them
again (as import strings, so this module imports no format) for a source tree run
without the distribution installed. A plug-in that fails to load is left out.
"""

from __future__ import annotations

from functools import cache
from importlib import import_module
from importlib.metadata import entry_points

from skillmotion_io.errors import UsageError
from skillmotion_io.exporters.base import ENTRY_POINT_GROUP, MotionExporter

BUILTIN = {
    "beyondmimic-npz": "skillmotion_io.exporters.npz_formats:BeyondMimicNpzExporter",
    "holosoma-npz": "skillmotion_io.exporters.npz_formats:HolosomaNpzExporter",
    "unitree-csv": "skillmotion_io.exporters.unitree_csv:UnitreeCsvExporter",
    "gmr-pkl": "skillmotion_io.exporters.gmr_pkl:GmrPklExporter",
}


def _load(target: str) -> type[MotionExporter]:
    module, _, name = target.partition(":")
    return getattr(import_module(module), name)


@cache
def available_exporters() -> dict[str, type[MotionExporter]]:
    """Exporters by format id, sorted: those registered as entry points, then any built-in missing there."""
    out: dict[str, type[MotionExporter]] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            cls = ep.load()
        except Exception:  # a broken plug-in must not take the others down with it
            continue
        if isinstance(cls, type) and issubclass(cls, MotionExporter):
            out.setdefault(ep.name, cls)
    for name, target in BUILTIN.items():
        if name not in out:
            out[name] = _load(target)
    return dict(sorted(out.items()))


def get_exporter(format_id: str) -> MotionExporter:
    exporters = available_exporters()
    if format_id not in exporters:
        raise UsageError(f"unknown export format {format_id!r}; known: {', '.join(exporters)}", field="--format")
    return exporters[format_id]()
