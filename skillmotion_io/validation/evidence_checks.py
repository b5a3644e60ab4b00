"""Layer 5: the execution evidence that composers read (SPEC.md sections 7.1 and 7.2).

An ``admission.evidence`` entry with ``check == "physical_trackability"`` records a
rollout of the asset with a tracker. Composers rank candidates by what it measured,
so a malformed value would silently change which asset is chosen: its fields are
checked here, as are the counts of ``perturbed_trackability`` entries (robustness under drawn
perturbations). Other checks' ``measured`` objects are free-form and not looked at.
"""

from __future__ import annotations

import math
from typing import Any

from skillmotion_io.core.findings import Finding

CHECK = "physical_trackability"
ROBUSTNESS_CHECK = "perturbed_trackability"  # section 7.2 (skillmotion_io.ingest.robustness writes it)
RAN = ("pass", "warn", "fail")  # results for which the rollout ran: mean_joint_error is required
PEAK_TOLERANCE = 1e-6  # rad: a mean of equal per-step values can exceed their maximum by rounding


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_integer(v: Any) -> bool:
    """An integer as JSON Schema counts it: a number without a fractional part (3 and 3.0)."""
    return _is_number(v) and float(v).is_integer()


def _entry_findings(i: int, ev: dict[str, Any], num_frames: int) -> list[Finding]:
    where = f"execution.admission.evidence[{i}].measured"
    m = ev.get("measured", {})
    m = m if isinstance(m, dict) else {}
    result = ev.get("result")
    out: list[Finding] = []

    def malformed(key: str, why: str) -> None:
        out.append(Finding.make("SKM512", f"{where}.{key}", f"physical_trackability evidence: {key} {why}",
                                m.get(key)))

    tracker = m.get("tracker")
    if not isinstance(tracker, str) or not tracker:
        malformed("tracker", "is missing" if "tracker" not in m else "is not a non-empty string")

    errors: dict[str, float] = {}
    for key in ("mean_joint_error", "peak_joint_error"):
        if key not in m:
            if key == "mean_joint_error" and result in RAN:
                malformed(key, f"is missing (required when the result is {result!r})")
            continue
        v = m[key]
        if v is None:
            if key == "mean_joint_error" and result in ("pass", "warn"):
                malformed(key, f"is null (a {result!r} rollout ran and measured it)")
        elif not _is_number(v):
            malformed(key, f"is not a number ({type(v).__name__})")
        elif v < 0:
            malformed(key, f"is negative ({v:g} rad)")
        else:
            errors[key] = float(v)
    if len(errors) == 2 and errors["peak_joint_error"] < errors["mean_joint_error"] - PEAK_TOLERANCE:
        out.append(Finding.make(
            "SKM513", f"{where}.peak_joint_error",
            f"physical_trackability evidence: peak_joint_error {errors['peak_joint_error']:g} rad is below "
            f"mean_joint_error {errors['mean_joint_error']:g} rad",
            {"mean_joint_error": errors["mean_joint_error"], "peak_joint_error": errors["peak_joint_error"]}))

    for key in ("fall_time", "clip_duration_s", "exit_falls_after_clip_s"):
        if key in m and not (m[key] is None and key == "fall_time"):
            if not _is_number(m[key]) or m[key] < 0:
                malformed(key, "is not a number >= 0" + (" or null" if key == "fall_time" else ""))
    if "fall_cause" in m and m["fall_cause"] is not None and not isinstance(m["fall_cause"], str):
        malformed("fall_cause", "is not a string or null")

    frames: list[tuple[str, list[Any]]] = []
    if "start_frame" in m and "start_frames" in m:
        malformed("start_frames", "is given together with start_frame (at most one of them)")
    if "start_frame" in m:
        frames.append(("start_frame", [m["start_frame"]]))
    if "start_frames" in m:
        sf = m["start_frames"]
        if not isinstance(sf, list) or not sf:
            malformed("start_frames", "is not a non-empty array of frame indices")
        else:
            frames.append(("start_frames", sf))
    if "checked_exit_frames" in m:
        cf = m["checked_exit_frames"]
        if not isinstance(cf, list):
            malformed("checked_exit_frames", "is not an array of frame indices")
        else:
            frames.append(("checked_exit_frames", cf))
    latest = m.get("latest_feasible_exit_frame")
    if latest is not None:
        checked = m.get("checked_exit_frames")
        if not _is_integer(latest):
            malformed("latest_feasible_exit_frame", "is not an integer frame index or null")
        elif not 0 <= latest < num_frames:
            frames.append(("latest_feasible_exit_frame", [latest]))  # SKM514, below
        elif isinstance(checked, list) and not any(_is_number(f) and f == latest for f in checked):
            malformed("latest_feasible_exit_frame", f"{latest:g} is not one of checked_exit_frames")
    for key, values in frames:
        if not all(_is_integer(v) for v in values):
            malformed(key, "holds a value that is not an integer frame index")
            continue
        outside = [int(v) for v in values if not 0 <= v < num_frames]
        if outside:
            out.append(Finding.make(
                "SKM514", f"{where}.{key}",
                f"physical_trackability evidence: {key} "
                f"{outside[0] if key in ('start_frame', 'latest_feasible_exit_frame') else outside[:5]} "
                f"outside the clip's frames [0, {num_frames})",
                outside[:20]))
    return out


def _robustness_findings(i: int, ev: dict[str, Any]) -> list[Finding]:
    """SKM518 for a ``perturbed_trackability`` entry (SPEC.md section 7.2) that ran: its tracker, conditions,
    draws and survived, and survived within [0, draws]."""
    if ev.get("result") not in RAN:
        return []
    where = f"execution.admission.evidence[{i}].measured"
    m = ev.get("measured", {})
    m = m if isinstance(m, dict) else {}
    out: list[Finding] = []

    def malformed(key: str, why: str) -> None:
        out.append(Finding.make("SKM518", f"{where}.{key}", f"perturbed_trackability evidence: {key} {why}",
                                m.get(key)))

    for key in ("tracker", "conditions"):
        v = m.get(key)
        if not isinstance(v, str) or not v:
            malformed(key, "is missing" if key not in m else "is not a non-empty string")
    if m.get("conditions") == "nominal":
        malformed("conditions", "is 'nominal' (robustness evidence is for a perturbation profile)")
    draws = float(m["draws"]) if _is_integer(m.get("draws")) else None
    survived = float(m["survived"]) if _is_integer(m.get("survived")) else None
    if draws is None or draws < 1:
        malformed("draws", "is missing" if "draws" not in m else "is not an integer of at least 1")
    if survived is None or survived < 0:
        malformed("survived", "is missing" if "survived" not in m else "is not a non-negative integer")
    elif draws is not None and survived > draws:
        malformed("survived", f"{survived:g} exceeds draws ({draws:g})")
    return out


def check_evidence(meta: dict[str, Any]) -> list[Finding]:
    """Findings for every ``physical_trackability`` and ``perturbed_trackability`` entry of
    ``execution.admission.evidence``."""
    num_frames = int(meta["trajectory"]["num_frames"])
    out: list[Finding] = []
    for i, ev in enumerate(meta["execution"]["admission"].get("evidence", [])):
        if isinstance(ev, dict) and ev.get("check") == CHECK:
            out += _entry_findings(i, ev, num_frames)
        elif isinstance(ev, dict) and ev.get("check") == ROBUSTNESS_CHECK:
            out += _robustness_findings(i, ev)
    return out
