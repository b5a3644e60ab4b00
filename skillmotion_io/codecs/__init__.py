"""Asset codecs, chosen by file name: ``*.skm.zarr``/``*.skm.zip`` (Zarr v3) and ``*.mcap``.

Codecs only load (tolerantly, into a :class:`RawAsset` whose findings say what was wrong
with the container) and write; they never validate. Reading with validation is
:func:`skillmotion_io.io.read_asset`, above both the codecs and validation.
"""

from __future__ import annotations

from pathlib import Path

from skillmotion_io.codecs.base import AssetCodec, RawAsset
from skillmotion_io.codecs.mcap_asset import McapAssetCodec
from skillmotion_io.codecs.zarr_asset import ZarrAssetCodec
from skillmotion_io.core.errors import UsageError
from skillmotion_io.model.asset import SkillAsset

CODECS: tuple[AssetCodec, ...] = (ZarrAssetCodec(), McapAssetCodec())
ASSET_SUFFIXES = tuple(s for c in CODECS for s in c.suffixes)


def is_asset_path(path: str | Path) -> bool:
    return any(Path(path).name.endswith(s) for s in ASSET_SUFFIXES)


def codec_for(path: str | Path) -> AssetCodec:
    p = Path(path)
    for codec in CODECS:
        if codec.handles(p):
            return codec
    raise UsageError(f"unknown asset file type; expected a name ending in {', '.join(ASSET_SUFFIXES)}",
                     path=p)


def load_raw(path: str | Path) -> RawAsset:
    """Read a container tolerantly (never raises for content problems)."""
    p = Path(path)
    try:
        codec = codec_for(p)
    except UsageError:
        raw = RawAsset(path=str(p), container="unknown")
        raw.fail("SKM101", "", f"not a SkillMotion asset file (expected a name ending in {', '.join(ASSET_SUFFIXES)})")
        return raw
    return codec.load_raw(p)


def write_asset(asset: SkillAsset, path: str | Path) -> Path:
    """Write atomically with the codec the file name selects."""
    p = Path(path)
    codec_for(p).write(asset, p)
    return p


__all__ = ["ASSET_SUFFIXES", "CODECS", "AssetCodec", "RawAsset", "codec_for", "is_asset_path", "load_raw",
           "write_asset"]
