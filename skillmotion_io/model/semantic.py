"""z: what a skill is and where it came from."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from skillmotion_io.jsonutil import to_jsonable
from skillmotion_io.model.composition import Composition

SOURCE_KINDS = ("motion_library", "rl_policy", "generative", "composed", "synthetic")


@dataclass(frozen=True, kw_only=True)
class Provenance:
    source_kind: str
    converter: str
    converter_version: str
    dataset: str | None = None
    original_file: str | None = None
    original_sha256: str | None = None
    licence: str | None = None
    created: str | None = None
    source_frame_range: tuple[int, int] | None = None
    source_fps: float | None = None
    parents: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict)
    composition: Composition | None = None  # source kind "composed": the segment table and boundary decisions
    # other source files found to hold the same clip (SPEC.md section 5): each {original_file,
    # original_sha256, dataset, converter, ...} as it would have been the asset's own
    also_from: tuple[dict[str, Any], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"source_kind": self.source_kind, "converter": self.converter,
                               "converter_version": self.converter_version}
        for key in ("dataset", "original_file", "original_sha256", "licence", "created", "source_fps"):
            value = getattr(self, key)
            if value is not None:
                out[key] = value
        if self.source_frame_range is not None:
            out["source_frame_range"] = list(self.source_frame_range)
        if self.parents:
            out["parents"] = list(self.parents)
        if self.details:
            out["details"] = to_jsonable(self.details)
        if self.composition is not None:
            out["composition"] = to_jsonable(self.composition.to_dict())
        if self.also_from:
            out["also_from"] = [to_jsonable(r) for r in self.also_from]
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Provenance:
        sfr = d.get("source_frame_range")
        return cls(
            source_kind=d["source_kind"], converter=d["converter"], converter_version=d["converter_version"],
            dataset=d.get("dataset"), original_file=d.get("original_file"),
            original_sha256=d.get("original_sha256"), licence=d.get("licence"), created=d.get("created"),
            source_frame_range=(int(sfr[0]), int(sfr[1])) if sfr is not None else None,
            source_fps=d.get("source_fps"), parents=tuple(d.get("parents", ())),
            details=dict(d.get("details", {})),
            composition=Composition.from_dict(d["composition"]) if d.get("composition") else None,
            also_from=tuple(dict(r) for r in d.get("also_from", ())),
        )


@dataclass(frozen=True, kw_only=True)
class MotionAttributes:
    motion_type: str  # "locomotion" or "stationary"
    duration_s: float
    direction: str | None = None
    speed_mps: float | None = None
    tags: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"motion_type": self.motion_type, "duration_s": float(self.duration_s)}
        if self.direction is not None:
            out["direction"] = self.direction
        if self.speed_mps is not None:
            out["speed_mps"] = float(self.speed_mps)
        if self.tags:
            out["tags"] = list(self.tags)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MotionAttributes:
        return cls(motion_type=d["motion_type"], duration_s=float(d["duration_s"]),
                   direction=d.get("direction"), speed_mps=d.get("speed_mps"), tags=tuple(d.get("tags", ())))


@dataclass(frozen=True, kw_only=True)
class SemanticDescriptor:
    label: str
    attributes: MotionAttributes
    provenance: Provenance
    aliases: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"label": self.label, "aliases": list(self.aliases), "attributes": self.attributes.to_dict(),
                "provenance": self.provenance.to_dict()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SemanticDescriptor:
        return cls(label=d["label"], aliases=tuple(d.get("aliases", ())),
                   attributes=MotionAttributes.from_dict(d["attributes"]),
                   provenance=Provenance.from_dict(d["provenance"]))
