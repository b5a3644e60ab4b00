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

from skillmotion_io.core.records import JsonRecord, codec

SEGMENT_KINDS = ("skill", "seam", "bridge", "blend")


_NONE = codec(omit="none")


def _verification(value: dict[str, float]) -> dict[str, float]:
    """Counts stay integers, the wall time a float."""
    return {k: float(v) if k == "wall_s" else int(v) for k, v in value.items()}


@dataclass(frozen=True, kw_only=True)
class CompositionSegment(JsonRecord, coerce="read"):
    name: str
    kind: str  # skill | seam | bridge | blend
    start_frame: int
    end_frame: int  # exclusive
    # the library asset a skill or bridge came from
    asset_id: str | None = field(default=None, metadata=_NONE)
    # the frames of that asset used, [start, end)
    source_frames: tuple[int, int] | None = field(default=None, metadata=_NONE)
    # the tracker that executes it (routed compositions); None: the executor's own
    tracker: str | None = field(default=None, metadata=_NONE)


@dataclass(frozen=True, kw_only=True)
class CompositionBoundary(JsonRecord):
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
    # the ranking score: d plus the execution-evidence penalty
    score: float | None = field(default=None, metadata=_NONE)
    # that penalty's terms (tracker in ``tracker``), written with the score
    evidence: dict[str, float] = field(default_factory=dict, metadata=codec(omit=lambda b: b.score is None))
    # the tracker whose evidence ranked the candidates
    tracker: str | None = field(default=None, metadata=_NONE)
    # what the composer had to settle for (least-violating transition, no bridge)
    warnings: tuple[str, ...] = field(default=(), metadata=codec(omit="empty"))
    # simulation check: tried, survived, chosen (rank; -1), wall_s
    verification: dict[str, float] | None = field(default=None, metadata=codec(omit="none", encode=_verification,
                                                                                 decode=dict))
    half_life_s: float | None = field(default=None, metadata=_NONE)  # a blend's offset half-life
    # the chosen transition's estimated probability of failing here
    risk: float | None = field(default=None, metadata=_NONE)
    # the model (and conditions, tracker) that estimated it, written with the risk
    risk_source: str | None = field(default=None, metadata=codec(omit=lambda b: b.risk is None))


@dataclass(frozen=True, kw_only=True)
class Composition(JsonRecord, order=("method", "plan", "segments", "boundaries", "config", "instruction")):
    method: str
    plan: tuple[str, ...]  # the skill labels in order
    segments: tuple[CompositionSegment, ...]
    boundaries: tuple[CompositionBoundary, ...]
    instruction: str | None = field(default=None, metadata=_NONE)
    config: dict[str, Any] = field(default_factory=dict)
