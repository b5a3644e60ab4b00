"""What every layer of skillmotion_io shares; it imports nothing of skillmotion_io but ``jsonutil``.

``codes`` (the stable finding codes), ``findings`` (Finding, Report), ``errors`` (the
error hierarchy, each error with a code), ``raw`` (RawAsset, what a container held
before validation) and ``records`` (the one codec that turns dataclass records into
JSON dicts and back). Codecs produce raw assets, validation turns them into reports, and
neither needs the other.
"""

from skillmotion_io.core.codes import CODES, CodeInfo, Severity
from skillmotion_io.core.errors import SkillMotionError
from skillmotion_io.core.findings import Finding, Report
from skillmotion_io.core.raw import RawAsset

__all__ = ["CODES", "CodeInfo", "Finding", "RawAsset", "Report", "Severity", "SkillMotionError"]
