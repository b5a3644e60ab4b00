"""The admission gate: what may enter a library as usable, with the evidence.

This first gate runs the format's validation layers; every check becomes evidence
and any error quarantines the asset with its reasons. Motion-consistency checks,
deterministic repairs and the physical-trackability hook (``TrackabilityCheck``,
implemented by the runner) extend it.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Protocol

from skillmotion_io.model import Admission, Evidence, SkillAsset
from skillmotion_io.model.execution import utc_now
from skillmotion_io.validation import Severity
from skillmotion_io.validation.validator import validate_asset
from skillmotion_io.version import LIBRARY_VERSION


class TrackabilityCheck(Protocol):
    """Implemented by the runner: can a tracker execute this asset? Returns evidence."""

    def __call__(self, asset: SkillAsset) -> Evidence: ...


def admit(asset: SkillAsset, *, trackability: TrackabilityCheck | None = None) -> SkillAsset:
    """The asset with ``execution.admission`` set to admitted or quarantined, and why."""
    report = validate_asset(asset)
    errors = [f for f in report.findings if f.severity is Severity.ERROR]
    warnings = [f for f in report.findings if f.severity is Severity.WARNING]
    now = utc_now()
    evidence = [Evidence(check="format_validation", result="fail" if errors else "warn" if warnings else "pass",
                         tool="skillmotion.validate", tool_version=LIBRARY_VERSION, time=now,
                         codes=tuple(sorted({f.code for f in report.findings})),
                         measured={f.code: f.measured for f in report.findings if f.measured is not None})]
    reasons = [f"{f.code} {f.field}: {f.message}" for f in errors]
    if trackability is not None and not errors:
        ev = trackability(asset)
        evidence.append(ev)
        if ev.result == "fail":
            reasons.append(f"not trackable: {ev.measured}")
    status = "quarantined" if reasons else "admitted"
    admission = Admission(status=status, evidence=tuple(evidence), reasons=tuple(reasons))
    return asset.replace(execution=replace(asset.execution, admission=admission))
