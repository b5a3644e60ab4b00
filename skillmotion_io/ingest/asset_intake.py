"""SkillMotion asset files (``.skm.zip``, ``.skm.zarr``, ``.mcap``) taken into a library through the gate.

An asset file is read and fully validated (every layer, its content checksum included) before it
is used: one that fails is refused with its first error's code, like a damaged source file. A
valid asset that was never gated (status ``pending``) goes through admission like a converted
clip; one already admitted, repaired or quarantined keeps the admission and evidence it carries
(re-gating would drop evidence, such as a tracker's, that this process cannot reproduce).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from skillmotion_io.codecs import is_asset_path
from skillmotion_io.io import read_asset
from skillmotion_io.model import SkillAsset

FORMAT_ID = "skillmotion"


def asset_files(paths: Iterable[Path]) -> tuple[list[Path], list[Path]]:
    """The asset files named or found under ``paths`` (a ``.skm.zarr`` folder is one file), and the paths
    that are neither an asset file nor a folder holding some."""
    found: list[Path] = []
    other: list[Path] = []
    for p in paths:
        if is_asset_path(p) and p.exists():
            found.append(p)
        elif p.is_dir():
            inside = sorted(f for f in p.rglob("*") if is_asset_path(f) and not _inside_store(f, p))
            (found.extend(inside) if inside else other.append(p))
        else:
            other.append(p)
    return found, other


def _inside_store(f: Path, root: Path) -> bool:
    return any(is_asset_path(parent) for parent in f.relative_to(root).parents if parent != Path("."))


def read_for_library(path: Path) -> tuple[SkillAsset, bool]:
    """The asset of ``path``, fully validated (raises InvalidAssetError with the codes), and whether it still
    needs the admission gate (never gated)."""
    asset = read_asset(path, check="full")
    return asset, asset.status == "pending"
