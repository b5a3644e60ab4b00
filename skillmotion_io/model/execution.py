"""e: how a skill is executed and the evidence that it may be."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from skillmotion_io.jsonutil import to_jsonable

ADMISSION_STATUSES = ("pending", "admitted", "quarantined", "repaired")
EVIDENCE_RESULTS = ("pass", "fail", "warn", "skip", "repaired")


def utc_now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


@dataclass(frozen=True, kw_only=True)
class Evidence:
    """One check that was run on the asset, with what it measured."""

    check: str
    result: str
    tool: str
    tool_version: str
    time: str
    measured: dict[str, Any] = field(default_factory=dict)
    codes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"check": self.check, "result": self.result, "tool": self.tool,
                               "tool_version": self.tool_version, "time": self.time}
        if self.measured:
            out["measured"] = to_jsonable(self.measured)
        if self.codes:
            out["codes"] = list(self.codes)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Evidence:
        return cls(check=d["check"], result=d["result"], tool=d["tool"], tool_version=d["tool_version"],
                   time=d["time"], measured=dict(d.get("measured", {})), codes=tuple(d.get("codes", ())))


@dataclass(frozen=True, kw_only=True)
class TrackerConfig:
    name: str
    version: str | None = None
    policy_sha256: str | None = None
    config: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name}
        if self.version is not None:
            out["version"] = self.version
        if self.policy_sha256 is not None:
            out["policy_sha256"] = self.policy_sha256
        if self.config:
            out["config"] = to_jsonable(self.config)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrackerConfig:
        return cls(name=d["name"], version=d.get("version"), policy_sha256=d.get("policy_sha256"),
                   config=dict(d.get("config", {})))


@dataclass(frozen=True, kw_only=True)
class InterfaceRequirements:
    reference_rate_hz: float
    control_rate_hz: float | None = None
    lookahead_frames: int = 0

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"reference_rate_hz": float(self.reference_rate_hz),
                               "lookahead_frames": int(self.lookahead_frames)}
        if self.control_rate_hz is not None:
            out["control_rate_hz"] = float(self.control_rate_hz)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> InterfaceRequirements:
        return cls(reference_rate_hz=float(d["reference_rate_hz"]), control_rate_hz=d.get("control_rate_hz"),
                   lookahead_frames=int(d.get("lookahead_frames", 0)))


@dataclass(frozen=True, kw_only=True)
class Admission:
    status: str = "pending"
    evidence: tuple[Evidence, ...] = ()
    reasons: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"status": self.status, "evidence": [e.to_dict() for e in self.evidence]}
        if self.reasons:
            out["reasons"] = list(self.reasons)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Admission:
        return cls(status=d["status"], evidence=tuple(Evidence.from_dict(e) for e in d.get("evidence", ())),
                   reasons=tuple(d.get("reasons", ())))


@dataclass(frozen=True, kw_only=True)
class ExecutionDescriptor:
    embodiment: str
    interface: InterfaceRequirements
    admission: Admission = Admission()
    locked_joints: tuple[str, ...] = ()
    tracker: TrackerConfig | None = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"embodiment": self.embodiment, "interface": self.interface.to_dict(),
                               "admission": self.admission.to_dict(),
                               "tracker": self.tracker.to_dict() if self.tracker else None}
        if self.locked_joints:
            out["locked_joints"] = list(self.locked_joints)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ExecutionDescriptor:
        tracker = d.get("tracker")
        return cls(embodiment=d["embodiment"], interface=InterfaceRequirements.from_dict(d["interface"]),
                   admission=Admission.from_dict(d["admission"]), locked_joints=tuple(d.get("locked_joints", ())),
                   tracker=TrackerConfig.from_dict(tracker) if tracker else None)
