"""The admission gate: what may enter a library as usable, with the evidence.

This gate runs the format's validation layers; every check becomes evidence. Tiny
joint-limit violations are repaired deterministically and revalidated; any other
error quarantines the asset with its reasons. Motion-consistency checks from forward
kinematics and the physical-trackability hook (``TrackabilityCheck``, implemented by
the runner) extend it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from importlib.metadata import EntryPoint
from typing import Protocol

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.core.findings import Finding
from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.model import Admission, Evidence, ExitFeasibility, SkillAsset, compute_boundaries
from skillmotion_io.model.execution import utc_now
from skillmotion_io.motion.build import rebuild_trajectory
from skillmotion_io.validation import Severity
from skillmotion_io.validation.evidence_checks import CHECK as TRACKABILITY_CHECK
from skillmotion_io.validation.evidence_checks import RAN  # a "skip" is no evidence (SPEC.md section 7.1)
from skillmotion_io.validation.validator import ValidationOptions, validate_asset
from skillmotion_io.version import LIBRARY_VERSION


@dataclass(frozen=True)
class TrackabilityResult:
    """Evidence that a tracker executed the asset (result pass, warn or fail) and its exit check."""

    evidence: Evidence
    exit_feasibility: ExitFeasibility | None = None


class TrackabilityCheck(Protocol):
    """Implemented by the runner (entry-point group ``skillmotion.trackability``): can a
    configured tracker execute this asset, and leave it into standing?"""

    def __call__(self, asset: SkillAsset) -> TrackabilityResult: ...


def _trackability_entry_point(name: str) -> EntryPoint:
    """The entry point registered under ``name`` in ``skillmotion.trackability``; an unknown name is a usage error."""
    from importlib.metadata import entry_points

    from skillmotion_io.core.errors import UsageError

    found = {ep.name: ep for ep in entry_points(group="skillmotion.trackability")}
    if name not in found:
        raise UsageError(f"no trackability check {name!r} is installed (known: {', '.join(sorted(found)) or 'none'})",
                         field="trackability")
    return found[name]


def load_trackability_check(name: str) -> TrackabilityCheck:
    """The check registered under ``name`` in the ``skillmotion.trackability`` entry-point group."""
    return _trackability_entry_point(name).load()()


@lru_cache(maxsize=8)
def cached_trackability_check(name: str) -> TrackabilityCheck:
    """The check named ``name``, built once per process: it holds a policy session, and every worker
    converting files, rolling out a policy or admitting generated motion reuses it for each asset."""
    return load_trackability_check(name)


def trackability_names(names: str) -> tuple[str, ...]:
    """``twist2,holosoma-loco`` as check names, in the order given (each once)."""
    from skillmotion_io.core.errors import UsageError

    parts = [n.strip() for n in names.split(",")]
    if not all(parts):
        raise UsageError(f"empty tracker name in {names!r} (give NAME[,NAME...])", field="trackability")
    return tuple(dict.fromkeys(parts))


def known_trackability_names(names: str) -> tuple[str, ...]:
    """:func:`trackability_names`, each one installed: the usage error :func:`load_trackability_checks` gives,
    without building a policy session in a process that will not run the checks."""
    parts = trackability_names(names)
    for n in parts:
        _trackability_entry_point(n)
    return parts


def load_trackability_checks(names: str) -> tuple[TrackabilityCheck, ...]:
    """One check per comma-separated name (``--check-tracking twist2,holosoma-loco``); an unknown name
    is a usage error."""
    return tuple(load_trackability_check(n) for n in trackability_names(names))


def cached_trackability_checks(names: str) -> tuple[TrackabilityCheck, ...]:
    """:func:`load_trackability_checks`, each check built once per process."""
    return tuple(cached_trackability_check(n) for n in trackability_names(names))


Trackability = TrackabilityCheck | Sequence[TrackabilityCheck]


REPAIRABLE_LIMIT_EXCESS_RAD = 0.05  # beyond this a limit violation is motion, not rounding: quarantine


def repair_joint_limits(asset: SkillAsset) -> tuple[SkillAsset, dict]:
    """Clip joint positions into the profile's limits and re-derive everything that depends on them."""
    traj = asset.trajectory
    profile = get_profile(asset.execution.embodiment)
    q = np.asarray(traj.joint_pos, dtype=np.float64)
    clipped = np.clip(q, profile.lower, profile.upper)
    changed = np.abs(clipped - q) > 0
    fixed = rebuild_trajectory(traj, joint_pos=clipped)
    measured = {"values_clipped": int(changed.sum()), "frames_affected": int(changed.any(axis=1).sum()),
                "max_excess_rad": float(np.abs(clipped - q).max()),
                "joints": sorted({traj.joint_names[j] for j in np.nonzero(changed.any(axis=0))[0]})}
    return asset.replace(trajectory=fixed, boundary=compute_boundaries(fixed)), measured


REPAIRABLE_QUAT_NORM_DEVIATION = 0.05  # beyond this a quaternion is garbage, not rounding
VELOCITY_CODES = ("SKM501", "SKM502", "SKM503")


def _is_repairable(f: Finding) -> bool:
    m = f.measured if isinstance(f.measured, dict) else {}
    if f.code == "SKM403":
        return m.get("max_excess_rad", np.inf) <= REPAIRABLE_LIMIT_EXCESS_RAD
    if f.code == "SKM304":
        return m.get("max_norm_deviation", np.inf) <= REPAIRABLE_QUAT_NORM_DEVIATION
    return f.code in VELOCITY_CODES


def _repairable(errors: list) -> bool:
    return bool(errors) and all(_is_repairable(f) for f in errors)


def repair(asset: SkillAsset, errors: list[Finding]) -> tuple[SkillAsset, list[Evidence]]:
    """Deterministic repairs for every error (all must be repairable), one piece of evidence each.

    Joint limits: clip. Quaternions slightly off unit norm: normalise. Velocities that
    are not the derivative of the positions: re-derive them (central differences).
    """
    codes = {f.code for f in errors}
    evidence = []
    now = utc_now()
    if "SKM403" in codes:
        asset, measured = repair_joint_limits(asset)
        evidence.append(Evidence(check="joint_limit_repair", result="repaired", tool="skillmotion.admission",
                                 tool_version=LIBRARY_VERSION, time=now, measured=measured, codes=("SKM403",)))
    if codes & {"SKM304", *VELOCITY_CODES}:
        traj = asset.trajectory
        body = None if traj.body_quat is None else rotations.quat_normalize(
            rotations.to_wxyz(np.asarray(traj.body_quat, dtype=np.float64), traj.quaternion_order))
        fixed = rebuild_trajectory(traj, body_quat_wxyz=body)  # normalises the root, re-derives velocities
        asset = asset.replace(trajectory=fixed, boundary=compute_boundaries(fixed))
        for code in sorted(codes & {"SKM304", *VELOCITY_CODES}):
            f = next(x for x in errors if x.code == code)
            check = "quaternion_normalisation" if code == "SKM304" else "velocity_rederivation"
            evidence.append(Evidence(check=check, result="repaired", tool="skillmotion.admission",
                                     tool_version=LIBRARY_VERSION, time=now, measured={"field": f.field,
                                                                                        "before": f.measured},
                                     codes=(code,)))
    return asset, evidence


def admit(asset: SkillAsset, *, trackability: Trackability | None = None,
          motion: bool = False) -> SkillAsset:
    """The asset with ``execution.admission`` set to admitted, repaired or quarantined, and why.

    Repairable errors (joint limits exceeded by at most 0.05 rad, quaternions at most
    0.05 off unit norm, velocities that are not the derivative of the positions) are
    repaired deterministically (see :func:`repair`), recorded as evidence, and the result
    is validated again. ``motion`` adds
    the forward-kinematics layer (ground penetration, foot skating, accelerations).

    ``trackability`` is one physical check or several (one per tracker): each records its
    ``physical_trackability`` evidence. The asset is quarantined only when every tracker failed
    it (a composer routing skills between trackers can still give it to one that passed); the exit
    feasibility recorded is the first tracker's that produced one, in the order given
    (:func:`add_trackability`, which also adds trackers to an asset gated earlier).
    """
    return admit_many([asset], trackability=trackability, motion=motion)[0]


@dataclass
class _Gated:
    asset: SkillAsset
    evidence: list[Evidence]
    reasons: list[str]  # the validation errors
    errors: bool


def admit_many(assets: Sequence[SkillAsset], *, trackability: Trackability | None = None,
               motion: bool = False) -> list[SkillAsset]:
    """:func:`admit` for many assets: a check with ``check_many`` (the runner's executes lockstep
    batches) gets all the assets that reach it at once. Each result is the asset admitted alone."""
    gated = [_validate(a, motion) for a in assets]
    out = [_admission(g) for g in gated]
    todo = [i for i, g in enumerate(gated) if not g.errors]
    if trackability is not None and todo:
        checks = tuple(trackability) if isinstance(trackability, Sequence) else (trackability,)
        per_check = [check_all(check, [out[i] for i in todo]) for check in checks]
        for j, i in enumerate(todo):
            out[i] = add_trackability(out[i], [results[j] for results in per_check])
    return out


def check_all(check: TrackabilityCheck, assets: Sequence[SkillAsset]) -> list[TrackabilityResult]:
    """``check`` on every asset, in order: one ``check_many`` call (a lockstep batch) where the check has it."""
    many = getattr(check, "check_many", None)
    return list(many(assets)) if many is not None else [check(a) for a in assets]


def _validate(asset: SkillAsset, motion: bool) -> _Gated:
    options = ValidationOptions(motion=motion)
    report = validate_asset(asset, options)
    repairs: list[Evidence] = []
    first_errors = [f for f in report.findings if f.severity is Severity.ERROR]
    if _repairable(first_errors):
        asset, repairs = repair(asset, first_errors)
        report = validate_asset(asset, options)
    errors = [f for f in report.findings if f.severity is Severity.ERROR]
    warnings = [f for f in report.findings if f.severity is Severity.WARNING]
    now = utc_now()
    evidence = [Evidence(check="format_validation", result="fail" if errors else "warn" if warnings else "pass",
                         tool="skillmotion.validate", tool_version=LIBRARY_VERSION, time=now,
                         codes=tuple(sorted({f.code for f in report.findings})),
                         measured={f.code: f.measured for f in report.findings if f.measured is not None})]
    reasons = [f"{f.code} {f.field}: {f.message}" for f in errors]
    return _Gated(asset=asset, evidence=repairs + evidence, reasons=reasons, errors=bool(errors))


def _admission(g: _Gated) -> SkillAsset:
    admission = decide_admission(g.evidence, g.reasons)
    return g.asset.replace(execution=replace(g.asset.execution, admission=admission))




def evidence_tracker(e: Evidence) -> str:
    """The tracker a ``physical_trackability`` entry is evidence for: its ``measured.tracker`` (else its tool)."""
    return str(e.measured.get("tracker") or e.tool)


def trackers_with_evidence(admission: Admission) -> set[str]:
    """The trackers an asset carries physical-trackability evidence from (a ``skip`` is none)."""
    return {evidence_tracker(e) for e in admission.evidence if e.check == TRACKABILITY_CHECK and e.result in RAN}


def passed_validation(admission: Admission) -> bool:
    """Whether the gate got as far as the trackability checks: the asset was gated and its format was valid."""
    return admission.status != "pending" and not any(e.check == "format_validation" and e.result == "fail"
                                                     for e in admission.evidence)


def decide_admission(evidence: Sequence[Evidence], errors: Sequence[str]) -> Admission:
    """The gate's rule, from everything it recorded: quarantined for any validation error, or when every
    tracker's latest physical-trackability evidence is a fail (a router can give an asset to a tracker that
    passed it); else repaired when a repair was made, else admitted."""
    latest = {evidence_tracker(e): e for e in evidence if e.check == TRACKABILITY_CHECK and e.result in RAN}
    reasons = list(errors)
    if latest and all(e.result == "fail" for e in latest.values()):
        reasons += [f"not trackable by {e.tool}: {e.measured}" for e in latest.values()]
    repairs = [e for e in evidence if e.result == "repaired"]
    status = "quarantined" if reasons else "repaired" if repairs else "admitted"
    if repairs and not reasons:
        reasons = [f"repaired: {e.check} {e.measured}" for e in repairs]
    return Admission(status=status, evidence=tuple(evidence), reasons=tuple(reasons))


def add_trackability(asset: SkillAsset, results: Sequence[TrackabilityResult]) -> SkillAsset:
    """A gated asset with further trackers' results: their evidence appended and its status decided again by
    :func:`decide_admission`, so an asset one tracker failed is admitted once another passes it. The first exit
    feasibility among ``results`` is recorded only where the asset has none (the composer may already splice
    by the recorded one). An asset whose validation failed stays quarantined, the evidence appended."""
    adm = asset.execution.admission
    evidence = (*adm.evidence, *(r.evidence for r in results))
    admission = decide_admission(evidence, []) if passed_validation(adm) else replace(adm, evidence=evidence)
    asset = asset.replace(execution=replace(asset.execution, admission=admission))
    feasibility = next((r.exit_feasibility for r in results if r.exit_feasibility is not None), None)
    if feasibility is not None and asset.boundary.exit.feasibility is None:
        asset = asset.replace(boundary=replace(asset.boundary, exit=replace(asset.boundary.exit,
                                                                            feasibility=feasibility)))
    return asset


def admit_composed(asset: SkillAsset, *, trackability: Trackability | None = None) -> SkillAsset:
    """A composed reference through the gate every library asset passes, before it enters a library.

    The same checks as :func:`admit` with the motion layer (as converted clips on the floor and
    the standing asset get), plus one piece of evidence from the composition itself: its
    boundaries' decisions and the warnings the composer recorded there (``warn`` when there
    are any). A reference that passes is ``admitted``, so ``skillmotion run LIB`` runs it like
    any other asset; one that fails is ``quarantined`` with its reasons.
    """
    comp = asset.semantic.provenance.composition
    admitted = admit(asset, trackability=trackability, motion=True)
    if comp is None:
        return admitted
    decisions: dict[str, int] = {}
    warnings: list[str] = []
    for b in comp.boundaries:
        decisions[b.decision] = decisions.get(b.decision, 0) + 1
        warnings += [f"boundary {b.index}: {w}" for w in getattr(b, "warnings", ())]
    measured: dict = {"method": comp.method, "plan": list(comp.plan), "boundaries": len(comp.boundaries),
                      "decisions": decisions, "parents": list(asset.semantic.provenance.parents)}
    if warnings:
        measured["warnings"] = warnings
    evidence = Evidence(check="composition", result="warn" if warnings else "pass", tool="skillmotion.composer",
                        tool_version=LIBRARY_VERSION, time=utc_now(), measured=measured)
    adm = admitted.execution.admission
    return admitted.replace(execution=replace(admitted.execution,
                                              admission=replace(adm, evidence=(*adm.evidence, evidence))))
