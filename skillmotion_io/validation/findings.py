"""Findings and reports, defined in :mod:`skillmotion_io.core.findings`; importable here too."""

from skillmotion_io.core.findings import Finding, Report

__all__ = ["Finding", "Report"]
