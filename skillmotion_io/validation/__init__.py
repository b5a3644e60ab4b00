"""Layered validation of SkillMotion assets: every finding has a stable code.

The validator functions are loaded lazily: codecs import ``findings`` from here,
and the validator imports the codecs.
"""

from typing import Any

from skillmotion_io.validation.codes import CODES, CodeInfo, Severity
from skillmotion_io.validation.findings import Finding, Report

_LAZY = ("ValidationOptions", "validate_asset", "validate_path", "validate_raw")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from skillmotion_io.validation import validator

        return getattr(validator, name)
    raise AttributeError(name)


__all__ = ["CODES", "CodeInfo", "Finding", "Report", "Severity", *_LAZY]
