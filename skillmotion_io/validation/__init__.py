"""Layered validation of SkillMotion assets: every finding has a stable code.

The codes and findings are defined in ``skillmotion_io.core`` (codecs and the library
store report container problems with them too); the layers run in ``validator``.
"""

from skillmotion_io.core.codes import CODES, CodeInfo, Severity
from skillmotion_io.core.findings import Finding, Report
from skillmotion_io.validation.validator import ValidationOptions, validate_asset, validate_path, validate_raw

__all__ = ["CODES", "CodeInfo", "Finding", "Report", "Severity", "ValidationOptions", "validate_asset",
           "validate_path", "validate_raw"]
