"""Findings and reports: what validation says about one file."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from skillmotion_io.core.codes import CODES, Severity
from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_io.jsonutil import to_jsonable


@dataclass(frozen=True, kw_only=True)
class Finding(JsonRecord, order=("code", "severity")):
    """One problem (or remark) about one field, with the value that was measured."""

    code: str
    field: str
    message: str
    measured: Any = dataclasses.field(default=None, metadata=codec(omit="none"))  # ``field`` is a field here
    severity: Severity = Severity.ERROR

    @classmethod
    def make(cls, code: str, field: str, message: str, measured: Any = None) -> Finding:
        return cls(code=code, field=field, message=message, measured=to_jsonable(measured),
                   severity=CODES[code].severity)

    def line(self, path: str) -> str:
        measured = f" (measured: {self.measured})" if self.measured is not None else ""
        return f"{path}: {self.code} {self.severity} [{self.field}] {self.message}{measured}"


@dataclass(kw_only=True)
class Report:
    """All findings for one path; ``valid`` follows the severity rule of SPEC.md section 11."""

    path: str
    asset_id: str | None = None
    findings: list[Finding] = field(default_factory=list)

    def add(self, code: str, field: str, message: str, measured: Any = None) -> None:
        self.findings.append(Finding.make(code, field, message, measured))

    def extend(self, findings: list[Finding]) -> None:
        self.findings.extend(findings)

    @property
    def codes(self) -> list[str]:
        return sorted({f.code for f in self.findings})

    def has_errors(self) -> bool:
        return any(f.severity is Severity.ERROR for f in self.findings)

    def is_valid(self, *, strict: bool = False) -> bool:
        bad = {Severity.ERROR, Severity.WARNING} if strict else {Severity.ERROR}
        return not any(f.severity in bad for f in self.findings)

    def to_dict(self, *, strict: bool = False) -> dict[str, Any]:
        return {"path": self.path, "id": self.asset_id, "valid": self.is_valid(strict=strict),
                "findings": [f.to_dict() for f in self.findings]}
