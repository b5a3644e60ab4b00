"""z: what a skill is and where it came from."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_io.jsonutil import to_jsonable
from skillmotion_io.model.composition import Composition

SOURCE_KINDS = ("motion_library", "rl_policy", "generative", "composed", "synthetic")


_NONE = codec(omit="none")
_EMPTY = codec(omit="empty")


def _composition(value: Composition) -> Any:
    return to_jsonable(value.to_dict())


@dataclass(frozen=True, kw_only=True)
class Provenance(JsonRecord, order=("source_kind", "converter", "converter_version", "dataset", "original_file",
                                    "original_sha256", "licence", "created", "source_fps")):
    source_kind: str
    converter: str
    converter_version: str
    dataset: str | None = field(default=None, metadata=_NONE)
    original_file: str | None = field(default=None, metadata=_NONE)
    original_sha256: str | None = field(default=None, metadata=_NONE)
    licence: str | None = field(default=None, metadata=_NONE)
    created: str | None = field(default=None, metadata=_NONE)
    source_frame_range: tuple[int, int] | None = field(default=None, metadata=_NONE)
    source_fps: float | None = field(default=None, metadata=codec(omit="none", coerce=False))  # as given
    parents: tuple[str, ...] = field(default=(), metadata=_EMPTY)
    details: dict[str, Any] = field(default_factory=dict, metadata=codec(omit="empty", encode=to_jsonable))
    # source kind "composed": the segment table and boundary decisions
    composition: Composition | None = field(default=None, metadata=codec(omit="none", encode=_composition))
    # other source files found to hold the same clip (SPEC.md section 5): each {original_file,
    # original_sha256, dataset, converter, ...} as it would have been the asset's own
    also_from: tuple[dict[str, Any], ...] = field(default=(), metadata=codec(omit="empty", encode=to_jsonable))


@dataclass(frozen=True, kw_only=True)
class MotionAttributes(JsonRecord):
    motion_type: str  # "locomotion" or "stationary"
    duration_s: float
    direction: str | None = field(default=None, metadata=_NONE)
    speed_mps: float | None = field(default=None, metadata=_NONE)
    tags: tuple[str, ...] = field(default=(), metadata=_EMPTY)


@dataclass(frozen=True, kw_only=True)
class SemanticDescriptor(JsonRecord, order=("label", "aliases")):
    label: str
    attributes: MotionAttributes
    provenance: Provenance
    aliases: tuple[str, ...] = ()
