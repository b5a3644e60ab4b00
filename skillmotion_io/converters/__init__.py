"""Source converters: a dataset's clip files become canonical SkillMotion assets.

Third-party formats plug in through the ``skillmotion.converters`` entry-point group
(SPEC.md section 9): the entry point names a ``SourceConverter`` subclass.
"""

from skillmotion_io.converters.base import ConvertedClip, SourceConverter, available_converters, get_converter

__all__ = ["ConvertedClip", "SourceConverter", "available_converters", "get_converter"]
