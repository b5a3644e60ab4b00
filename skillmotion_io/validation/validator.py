"""Runs the validation layers in order (SPEC.md section 11).

A layer runs only on what the previous layers accepted, so one defect yields one
finding instead of a cascade: a container error stops everything, a schema error
stops the array layers, an array that fails its shape is left out of later checks.

Validation sits above the codecs and the library store: it judges raw assets (what a
codec or the store loaded, see ``core.raw``) and in-memory assets, and ``validate_path``
loads a file or every asset of a library through them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from skillmotion_io.codecs import load_raw
from skillmotion_io.core.codes import matches
from skillmotion_io.core.findings import Report
from skillmotion_io.core.raw import RawAsset
from skillmotion_io.library.store import is_library, validate_library
from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.validation.array_checks import check_arrays, check_checksum
from skillmotion_io.validation.consistency_checks import check_boundaries, check_consistency
from skillmotion_io.validation.embodiment_checks import check_embodiment, load_profile
from skillmotion_io.validation.evidence_checks import check_evidence
from skillmotion_io.validation.schema_checks import check_version_and_schema


@dataclass(frozen=True, kw_only=True)
class ValidationOptions:
    """``select``: report only these codes or code prefixes; ``structure_only``: layers 1-3;
    ``motion``: also layer 6 (forward kinematics of the embodiment's model)."""

    select: tuple[str, ...] | None = None
    strict: bool = False
    structure_only: bool = False
    motion: bool = False


DEFAULT_OPTIONS = ValidationOptions()
# The checksum is verified only over arrays that all passed their structural checks (SPEC.md section
# 4.4): a missing, unreadable, misshapen, mistyped, miscounted or non-finite array is reported by its
# own code, never also as SKM107 (SKM303's NaN payload bits, say, must not decide the finding).
CHECKSUM_PRECONDITIONS = ("SKM104", "SKM105", "SKM301", "SKM302", "SKM303", "SKM305", "SKM308")


def _run_layers(raw: RawAsset, options: ValidationOptions) -> Report:
    report = Report(path=raw.path)
    report.extend(raw.findings)
    if report.has_errors() or raw.metadata is None:
        return report
    meta = raw.metadata
    report.asset_id = meta.get("id") if isinstance(meta.get("id"), str) else None
    findings, go_on = check_version_and_schema(meta)
    report.extend(findings)
    if not go_on:
        return report
    findings, good = check_arrays(meta, raw.arrays, raw.unreadable)
    report.extend(findings)
    if len(good) == len(raw.arrays) and not raw.unreadable and not any(
            f.code in CHECKSUM_PRECONDITIONS for f in findings):
        mismatch = check_checksum(meta, good)
        report.extend(mismatch)
        if mismatch:  # the arrays are not those the metadata describes: nothing later would be meaningful
            return report
    if options.structure_only:
        return report
    profile, findings = load_profile(meta)
    report.extend(findings)
    if profile is not None:
        report.extend(check_embodiment(meta, good, profile))
    report.extend(check_consistency(meta, good))
    report.extend(check_boundaries(meta, good))
    report.extend(check_evidence(meta))
    if options.motion and profile is not None and not report.has_errors():
        from skillmotion_io.kinematics import kinematics_for  # imports MuJoCo; only this layer needs it
        from skillmotion_io.validation.motion_checks import check_motion

        report.extend(check_motion(meta, good, kinematics_for(profile.name)))
    return report


def _select(report: Report, options: ValidationOptions) -> Report:
    if options.select:
        report.findings = [f for f in report.findings if matches(f.code, options.select)]
    return report


def validate_raw(raw: RawAsset, options: ValidationOptions = DEFAULT_OPTIONS) -> Report:
    return _select(_run_layers(raw, options), options)


def validate_asset(asset: SkillAsset, options: ValidationOptions = DEFAULT_OPTIONS, *,
                   path: str = "<memory>") -> Report:
    """Validate an in-memory asset exactly as if it had been written and read back."""
    raw = RawAsset(path=path, container="memory", metadata=asset.to_metadata(),
                   arrays=dict(asset.trajectory.arrays()))
    return validate_raw(raw, options)


def validate_path(path: str | Path, options: ValidationOptions = DEFAULT_OPTIONS) -> list[Report]:
    """Reports for an asset file, or one report per asset of a library store."""
    path = Path(path)
    if is_library(path):
        return [_select(r, options) for r in validate_library(path, lambda raw: _run_layers(raw, options))]
    return [validate_raw(load_raw(path), options)]
