"""e: how a skill is executed and the evidence that it may be."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_io.jsonutil import to_jsonable

ADMISSION_STATUSES = ("pending", "admitted", "quarantined", "repaired")
EVIDENCE_RESULTS = ("pass", "fail", "warn", "skip", "repaired")


def utc_now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


_NONE = codec(omit="none")
_EMPTY = codec(omit="empty")
_JSON = codec(omit="empty", encode=to_jsonable)


@dataclass(frozen=True, kw_only=True)
class Evidence(JsonRecord):
    """One check that was run on the asset, with what it measured."""

    check: str
    result: str
    tool: str
    tool_version: str
    time: str
    measured: dict[str, Any] = field(default_factory=dict, metadata=_JSON)
    codes: tuple[str, ...] = field(default=(), metadata=_EMPTY)


@dataclass(frozen=True, kw_only=True)
class TrackerConfig(JsonRecord):
    name: str
    version: str | None = field(default=None, metadata=_NONE)
    policy_sha256: str | None = field(default=None, metadata=_NONE)
    config: dict[str, Any] = field(default_factory=dict, metadata=_JSON)


@dataclass(frozen=True, kw_only=True)
class InterfaceRequirements(JsonRecord, order=("reference_rate_hz", "lookahead_frames")):
    reference_rate_hz: float
    control_rate_hz: float | None = field(default=None, metadata=_NONE)
    lookahead_frames: int = 0


@dataclass(frozen=True, kw_only=True)
class Admission(JsonRecord):
    status: str = "pending"
    evidence: tuple[Evidence, ...] = ()
    reasons: tuple[str, ...] = field(default=(), metadata=_EMPTY)


@dataclass(frozen=True, kw_only=True)
class ExecutionDescriptor(JsonRecord, order=("embodiment", "interface", "admission", "tracker")):
    embodiment: str
    interface: InterfaceRequirements
    admission: Admission = Admission()
    locked_joints: tuple[str, ...] = field(default=(), metadata=_EMPTY)
    tracker: TrackerConfig | None = None
