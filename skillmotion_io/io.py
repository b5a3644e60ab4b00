"""Reading and writing asset files, with validation: the layer above the codecs and validation.

The codecs load containers tolerantly and write them; validation judges what was
loaded. :func:`read_asset` does both, in that order, and returns the typed asset or
raises with every error finding. :func:`validate_path` (one report per asset of a file
or a library) and the codec functions are re-exported, so that callers that read, write
and check files need only this module.
"""

from __future__ import annotations

from pathlib import Path

from skillmotion_io.codecs import ASSET_SUFFIXES, codec_for, is_asset_path, load_raw, write_asset
from skillmotion_io.core.errors import ContainerError, InvalidAssetError
from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.validation.validator import ValidationOptions, validate_path, validate_raw


def read_asset(path: str | Path, *, check: str = "structure") -> SkillAsset:
    """Read and check an asset; ``check`` is 'structure' (layers 1-3), 'full' or 'none'.

    Raises InvalidAssetError (with every error finding) when the checks fail.
    """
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


__all__ = ["ASSET_SUFFIXES", "codec_for", "is_asset_path", "load_raw", "read_asset", "validate_path",
           "write_asset"]
