"""Source converters: a dataset's clip files become canonical SkillMotion assets.

Third-party formats plug in through the ``skillmotion.converters`` entry-point group
(SPEC.md section 14): the entry point names a ``SourceConverter`` subclass. The built-in
formats are registered in the same group (``converters.registry``).
"""

from skillmotion_io.converters.base import ConvertedClip, SourceConverter
from skillmotion_io.converters.registry import available_converters, get_converter

__all__ = ["ConvertedClip", "SourceConverter", "available_converters", "get_converter"]
