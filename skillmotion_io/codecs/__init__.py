"""Asset codecs, chosen by file name: ``*.skm.zarr``/``*.skm.zip`` (Zarr v3) and ``*.mcap``."""

from __future__ import annotations

from pathlib import Path

from skillmotion_io.codecs.base import AssetCodec, RawAsset
from skillmotion_io.codecs.mcap_asset import McapAssetCodec
from skillmotion_io.codecs.zarr_asset import ZarrAssetCodec
from skillmotion_io.errors import ContainerError, InvalidAssetError, UsageError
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


def read_asset(path: str | Path, *, check: str = "structure") -> SkillAsset:
    """Read and check an asset; ``check`` is 'structure' (layers 1-3), 'full' or 'none'.

    Raises InvalidAssetError (with every error finding) when the checks fail.
    """
    from skillmotion_io.validation.validator import ValidationOptions, validate_raw

    raw = load_raw(path)
    if check != "none":
        report = validate_raw(raw, ValidationOptions(structure_only=check == "structure"))
        errors = [f for f in report.findings if f.severity == "error"]
        if errors:
            first = errors[0]
            cls = ContainerError if first.code.startswith("SKM1") else InvalidAssetError
            extra = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
            err = cls(first.message + extra, code=first.code, path=path, field=first.field)
            err.findings = errors
            raise err
    if raw.metadata is None:
        raise ContainerError("no metadata", path=path)
    return SkillAsset.from_parts(raw.metadata, raw.arrays)


def write_asset(asset: SkillAsset, path: str | Path) -> Path:
    """Write atomically with the codec the file name selects."""
    p = Path(path)
    codec_for(p).write(asset, p)
    return p


__all__ = ["ASSET_SUFFIXES", "CODECS", "AssetCodec", "RawAsset", "codec_for", "is_asset_path", "load_raw",
           "read_asset", "write_asset"]
