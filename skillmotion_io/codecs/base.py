"""The codec interface: how an asset container is read (tolerantly) and written."""

from __future__ import annotations

import abc
from pathlib import Path

from skillmotion_io.core.raw import RawAsset
from skillmotion_io.model.asset import SkillAsset

METADATA_KEY = "skillmotion"

__all__ = ["METADATA_KEY", "AssetCodec", "RawAsset"]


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
