"""The codec interface: how an asset container is read (tolerantly) and written."""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.validation.findings import Finding

METADATA_KEY = "skillmotion"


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


class AssetCodec(abc.ABC):
    """One container format for single assets (Zarr group, zip, MCAP)."""

    name: str
    suffixes: tuple[str, ...]

    def handles(self, path: Path) -> bool:
        return any(path.name.endswith(s) for s in self.suffixes)

    @abc.abstractmethod
    def load_raw(self, path: Path) -> RawAsset:
        """Read metadata and arrays; never raises for content problems."""

    @abc.abstractmethod
    def write(self, asset: SkillAsset, path: Path) -> None:
        """Write ``asset`` atomically to ``path`` (replacing what was there)."""
