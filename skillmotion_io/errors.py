"""The error hierarchy, defined in :mod:`skillmotion_io.core.errors`; importable here too."""

from skillmotion_io.core.errors import (
    AssetError,
    ContainerError,
    ConversionError,
    FormatVersionError,
    InvalidAssetError,
    LibraryError,
    ProfileError,
    SkillMotionError,
    UsageError,
)

__all__ = ["AssetError", "ContainerError", "ConversionError", "FormatVersionError", "InvalidAssetError",
           "LibraryError", "ProfileError", "SkillMotionError", "UsageError"]
