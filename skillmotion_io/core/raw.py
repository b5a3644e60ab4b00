"""The raw asset: what a container held, before any judgement about it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skillmotion_io.core.findings import Finding


@dataclass(kw_only=True)
class RawAsset:
    """What a container held, before any judgement about it.

    Readers never raise on bad content: problems become ``findings`` and whatever
    could be read is kept, so validation can report everything at once.
    """

    path: str
    container: str
    metadata: dict[str, Any] | None = None
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    findings: list[Finding] = field(default_factory=list)
    # arrays whose bytes could not be decoded: validation must not call them missing
    unreadable: set[str] = field(default_factory=set)

    def fail(self, code: str, field_: str, message: str, measured: Any = None) -> None:
        self.findings.append(Finding.make(code, field_, message, measured))
