"""The finding codes, defined in :mod:`skillmotion_io.core.codes`; importable here too."""

from skillmotion_io.core.codes import CODES, CodeInfo, Severity, matches, severity_of

__all__ = ["CODES", "CodeInfo", "Severity", "matches", "severity_of"]
