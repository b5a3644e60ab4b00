"""The registry of stable finding codes.

Codes never change meaning once published; a retired code is never reused.
SPEC.md section 11 documents each of them (a test keeps the two in step).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Severity(StrEnum):
    """How bad a finding is: errors make a file invalid, warnings do under --strict."""

    ERROR = "error"
    WARNING = "warning"
    INFO = "info"


@dataclass(frozen=True, kw_only=True)
class CodeInfo:
    code: str
    severity: Severity
    layer: str
    title: str


_E, _W, _I = Severity.ERROR, Severity.WARNING, Severity.INFO

_TABLE: tuple[tuple[str, Severity, str, str], ...] = (
    # layer 1: the container
    ("SKM101", _E, "container", "container unreadable: not a Zarr group, zip store or MCAP file, or missing"),
    ("SKM102", _E, "container", "metadata is not valid JSON"),
    ("SKM103", _E, "container", "SkillMotion metadata missing from the container"),
    ("SKM104", _E, "arrays", "required array missing"),
    ("SKM105", _E, "container", "array data unreadable (truncated or corrupt chunk)"),
    ("SKM106", _E, "container", "MCAP stream truncated; the complete messages before the cut were recovered"),
    ("SKM108", _E, "container", "MCAP frame messages missing, duplicated or out of order"),
    # layer 2: schema and version
    ("SKM201", _E, "schema", "metadata violates the JSON Schema"),
    ("SKM202", _E, "version", "unsupported format MAJOR version"),
    ("SKM203", _I, "version", "newer format MINOR version: unknown fields ignored"),
    ("SKM204", _E, "version", "a must-understand field is not understood by this reader"),
    ("SKM205", _W, "schema", "unknown metadata field (ignored)"),
    # layer 3: arrays
    ("SKM301", _E, "arrays", "array shape does not match the spec"),
    ("SKM302", _E, "arrays", "array dtype not allowed or not the declared trajectory.dtype"),
    ("SKM303", _E, "arrays", "non-finite values (NaN or infinity)"),
    ("SKM304", _E, "arrays", "quaternion not of unit norm"),
    ("SKM305", _E, "arrays", "frame count differs from trajectory.num_frames"),
    ("SKM306", _E, "arrays", "frame rate outside the plausible range [1, 1000] Hz"),
    ("SKM307", _W, "arrays", "frame rate is not the canonical 30 Hz"),
    ("SKM308", _E, "arrays", "body arrays and trajectory.body_names disagree"),
    ("SKM107", _E, "arrays", "content checksum does not match the arrays"),
    ("SKM309", _E, "arrays", "execution.interface.reference_rate_hz differs from trajectory.fps"),
    ("SKM310", _W, "arrays", "semantic.attributes.duration_s differs from (T - 1) / fps"),
    # layer 4: embodiment
    ("SKM401", _E, "embodiment", "unknown embodiment profile"),
    ("SKM402", _E, "embodiment", "joint names do not match the embodiment profile"),
    ("SKM403", _E, "embodiment", "joint position outside the profile's joint limits"),
    ("SKM404", _W, "embodiment", "joint velocity above the profile's velocity limit"),
    ("SKM405", _E, "embodiment", "contact bodies or locked joints not in the embodiment profile"),
    # layer 5: consistency
    ("SKM501", _E, "consistency", "joint velocities are not the time derivative of joint positions"),
    ("SKM502", _E, "consistency", "root linear velocity is not the time derivative of root position"),
    ("SKM503", _E, "consistency", "root angular velocity does not match the root orientation's rate"),
    ("SKM504", _E, "consistency", "foot contacts outside [0, 1]"),
    ("SKM505", _E, "consistency", "contact confidence outside [0, 1]"),
    ("SKM506", _E, "boundary", "boundary window outside the clip, empty, or exit before entry"),
    ("SKM507", _E, "boundary", "candidate splice frame outside its boundary window"),
    ("SKM508", _W, "boundary", "boundary profile disagrees with the arrays at its frame"),
    # layer 6: motion
    ("SKM509", _E, "motion", "collision geometry more than 5 cm below the floor (forward kinematics)"),
    ("SKM510", _W, "motion", "a foot slides along the floor (foot skating, forward kinematics)"),
    ("SKM511", _W, "motion", "joint or root acceleration above the plausible bound"),
    # layer 5: the execution evidence composers read (section 7.1)
    ("SKM512", _E, "execution", "physical_trackability evidence field missing, or not of its type or range"),
    ("SKM513", _E, "execution", "physical_trackability evidence: peak joint error below the mean joint error"),
    ("SKM514", _E, "execution", "physical_trackability evidence names a frame outside the clip"),
    # layer 5: boundary and composition metadata against the clip
    ("SKM515", _E, "boundary", "boundary profile frame is not its window's boundary frame"),
    ("SKM516", _E, "boundary", "composition segments do not cover [0, T) in order without gaps or overlaps"),
    ("SKM517", _E, "boundary", "exit feasibility: latest_feasible_frame not one of checked_frames, or a frame "
                               "outside the clip"),
    # layer 5: robustness evidence (section 7.2)
    ("SKM518", _E, "execution", "perturbed_trackability evidence field missing, or not of its type or range"),
    # libraries
    ("SKM601", _E, "library", "library index unreadable or inconsistent with its arrays"),
    ("SKM602", _E, "library", "asset id unknown in the library"),
)

CODES: dict[str, CodeInfo] = {
    code: CodeInfo(code=code, severity=sev, layer=layer, title=title) for code, sev, layer, title in _TABLE
}


def severity_of(code: str) -> Severity:
    return CODES[code].severity


def matches(code: str, selectors: tuple[str, ...] | None) -> bool:
    """True when ``code`` is selected: selectors are codes or code prefixes (``SKM3``)."""
    if not selectors:
        return True
    return any(code.startswith(sel) for sel in selectors)
