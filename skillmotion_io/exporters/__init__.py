"""Exporters: SkillMotion assets written in the field's motion formats (the way back out).

Third-party formats plug in through the ``skillmotion.exporters`` entry-point group
(SPEC.md section 14): the entry point names a ``MotionExporter`` subclass.
"""

from skillmotion_io.exporters.base import ExportedFile, MotionExporter
from skillmotion_io.exporters.registry import available_exporters, get_exporter

__all__ = ["ExportedFile", "MotionExporter", "available_exporters", "get_exporter"]
