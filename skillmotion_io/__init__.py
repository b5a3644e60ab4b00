"""skillmotion_io: the SkillMotion data model, codecs, validation and library store."""

from skillmotion_io.core.errors import SkillMotionError
from skillmotion_io.io import load_raw, read_asset, write_asset
from skillmotion_io.model import SkillAsset, Trajectory
from skillmotion_io.version import FORMAT_VERSION, LIBRARY_VERSION

__version__ = LIBRARY_VERSION

__all__ = ["FORMAT_VERSION", "LIBRARY_VERSION", "SkillAsset", "SkillMotionError", "Trajectory", "load_raw",
           "read_asset", "write_asset", "__version__"]
