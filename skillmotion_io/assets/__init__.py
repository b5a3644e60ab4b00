"""Pinned third-party assets (robot models, policies): registry and cache manager."""

from skillmotion_io.assets.manager import (
    FetchResult,
    asset_path,
    cache_dir,
    fetch,
    is_fetched,
    mirror_dirs,
    package_dir,
    robot_model_path,
)
from skillmotion_io.assets.packages import PACKAGES, ROBOT_MODELS, AssetPackage

__all__ = ["PACKAGES", "ROBOT_MODELS", "AssetPackage", "FetchResult", "asset_path", "cache_dir", "fetch",
           "is_fetched", "mirror_dirs", "package_dir", "robot_model_path"]
