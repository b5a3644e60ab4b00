"""How a composed asset was made: its segment table and each boundary's decision.

A composed reference (source kind ``composed``) is an ordinary asset whose frames
come from several skills joined by seams and bridges. The runner reads the segment
table to report each skill and transition separately, and, where segments name their
tracker (a routed composition: the CHOREO paper's k_i per skill), to hand over between
trackers; the viewer colours it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

SEGMENT_KINDS = ("skill", "seam", "bridge", "blend")


@dataclass(frozen=True, kw_only=True)
class CompositionSegment:
    name: str
    kind: str  # skill | seam | bridge | blend
    start_frame: int
    end_frame: int  # exclusive
    asset_id: str | None = None  # the library asset a skill or bridge came from
    source_frames: tuple[int, int] | None = None  # the frames of that asset used, [start, end)
    tracker: str | None = None  # the tracker that executes it (routed compositions); None: the executor's own

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "kind": self.kind, "start_frame": self.start_frame,
                               "end_frame": self.end_frame}
        if self.asset_id is not None:
            out["asset_id"] = self.asset_id
        if self.source_frames is not None:
            out["source_frames"] = list(self.source_frames)
        if self.tracker is not None:
            out["tracker"] = self.tracker
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CompositionSegment:
        sf = d.get("source_frames")
        return cls(name=d["name"], kind=d["kind"], start_frame=int(d["start_frame"]), end_frame=int(d["end_frame"]),
                   asset_id=d.get("asset_id"), source_frames=None if sf is None else (int(sf[0]), int(sf[1])),
                   tracker=d.get("tracker"))


@dataclass(frozen=True, kw_only=True)
class CompositionBoundary:
    """The transition between skill ``index`` and ``index + 1``."""

    index: int
    from_asset: str
    to_asset: str
    d: float  # boundary mismatch at the chosen splice pair
    terms: dict[str, float]  # its parts: q, qd, h, v, c
    decision: str  # seam | bridge | blend | cut (CHOREO) | direct | hermite (baselines)
    seam_s: float
    exit_frame: int  # splice frame in the predecessor
    entry_frame: int  # splice frame in the successor
    rejected: tuple[str, ...] = ()  # candidates rejected by validation, and why
    score: float | None = None  # the ranking score: d plus the execution-evidence penalty
    evidence: dict[str, float] = field(default_factory=dict)  # that penalty's terms (tracker in ``tracker``)
    tracker: str | None = None  # the tracker whose evidence ranked the candidates
    warnings: tuple[str, ...] = ()  # what the composer had to settle for (least-violating transition, no bridge)
    verification: dict[str, float] | None = None  # simulation check: tried, survived, chosen (rank; -1), wall_s
    half_life_s: float | None = None  # a blend's offset half-life
    risk: float | None = None  # the chosen transition's estimated probability of failing here
    risk_source: str | None = None  # the model (and conditions, tracker) that estimated it

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"index": self.index, "from_asset": self.from_asset, "to_asset": self.to_asset,
                               "d": float(self.d), "terms": {k: float(v) for k, v in self.terms.items()},
                               "decision": self.decision, "seam_s": float(self.seam_s), "exit_frame": self.exit_frame, "entry_frame": self.entry_frame,
                               "rejected": list(self.rejected)}
        if self.score is not None:
            out["score"] = float(self.score)
            out["evidence"] = {k: float(v) for k, v in self.evidence.items()}
        if self.tracker is not None:
            out["tracker"] = self.tracker
        if self.warnings:
            out["warnings"] = list(self.warnings)
        if self.verification is not None:
            out["verification"] = {k: float(v) if k == "wall_s" else int(v) for k, v in self.verification.items()}
        if self.half_life_s is not None:
            out["half_life_s"] = float(self.half_life_s)
        if self.risk is not None:
            out["risk"] = float(self.risk)
            out["risk_source"] = self.risk_source
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CompositionBoundary:
        return cls(index=int(d["index"]), from_asset=d["from_asset"], to_asset=d["to_asset"], d=float(d["d"]),
                   terms={k: float(v) for k, v in d["terms"].items()}, decision=d["decision"],
                   seam_s=float(d["seam_s"]), exit_frame=int(d["exit_frame"]), entry_frame=int(d["entry_frame"]),
                   rejected=tuple(d.get("rejected", ())), score=None if d.get("score") is None else float(d["score"]),
                   evidence={k: float(v) for k, v in d.get("evidence", {}).items()}, tracker=d.get("tracker"),
                   warnings=tuple(d.get("warnings", ())),
                   verification=None if d.get("verification") is None else dict(d["verification"]),
                   half_life_s=None if d.get("half_life_s") is None else float(d["half_life_s"]),
                   risk=None if d.get("risk") is None else float(d["risk"]), risk_source=d.get("risk_source"))


@dataclass(frozen=True, kw_only=True)
class Composition:
    method: str
    plan: tuple[str, ...]  # the skill labels in order
    segments: tuple[CompositionSegment, ...]
    boundaries: tuple[CompositionBoundary, ...]
    instruction: str | None = None
    config: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"method": self.method, "plan": list(self.plan),
                               "segments": [s.to_dict() for s in self.segments],
                               "boundaries": [b.to_dict() for b in self.boundaries], "config": dict(self.config)}
        if self.instruction is not None:
            out["instruction"] = self.instruction
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Composition:
        return cls(method=d["method"], plan=tuple(d["plan"]),
                   segments=tuple(CompositionSegment.from_dict(s) for s in d["segments"]),
                   boundaries=tuple(CompositionBoundary.from_dict(b) for b in d["boundaries"]),
                   instruction=d.get("instruction"), config=dict(d.get("config", {})))
