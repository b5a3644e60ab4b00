"""The transition-feasibility model: a boundary's risk for one tracker under perturbed execution, fitted on
recorded boundaries.

The prior model (``skillmotion_composer.transition_risk.PriorRiskModel``) prices a transition from two
hand-set coefficients. This one is a logistic model fitted on the benchmark's recorded boundaries, each with
the transition that was executed and whether the robot fell between the transition's start and two seconds
into the next skill (the window a transition can be blamed for, longer than the runner's five-step entry
window, which misses falls that the jump or the seam started). It reads what the composer knows when it
chooses: the kind of transition, its seconds of synthetic reference, the splice pair's mismatch d, and the
reference's joint and root speeds at the exit and entry frames.

Each model is an artifact (``skillmotion_composer/models/transition_feasibility*.json``, one per tracker:
trackers fail at boundaries differently, so one tracker's records do not price another's transitions) with
its card: the records it was fitted on (their sha256), its features and coefficients, the held-out score,
and the command that refits it (``python -m skillmotion_bench.feasibility_fit``). A model applies to the
trackers and conditions its card names; elsewhere the composer keeps the prior.

A model also records its support: per kind, the range of transition lengths its records held. It prices
only what it has seen, so an option outside that range (a seam far shorter than any the tracker executed)
is not offered where the model chooses: a logistic model's duration term extrapolates without limit.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from fnmatch import fnmatch
from functools import cache
from importlib.resources import files
from typing import Any, Self

import numpy as np

from skillmotion_io.core.records import JsonRecord, codec

ARTIFACT = "transition_feasibility.json"  # TWIST2's; every other tracker's is transition_feasibility.TRACKER.json
ARTIFACT_GLOB = "transition_feasibility*.json"
# the benchmark's decisions, as transition kinds (the baselines' names for them)
KIND_OF = {"cut": "cut", "direct": "cut", "blend": "blend", "seam": "seam", "hermite": "seam", "bridge": "bridge"}
SUPPORT_SLACK_S = 1e-6  # frame-quantised lengths compare equal across float round-off
FEATURES = ("cut", "blend", "bridge", "seam_log_s", "blend_log_s", "bridge_log_s", "d", "cut_d", "joint_speed_exit",
            "joint_speed_entry", "root_speed_exit", "root_speed_entry")


@dataclass(frozen=True)
class PairState:
    """The splice pair's reference speeds at the exit and the entry frame (the same for every option)."""

    joint_speed_exit: float
    joint_speed_entry: float
    root_speed_exit: float
    root_speed_entry: float

    @classmethod
    def of(cls, prev_qd: np.ndarray, prev_vel: np.ndarray, succ_qd: np.ndarray, succ_vel: np.ndarray) -> PairState:
        """From the predecessor's joint and root velocity at the exit frame and the successor's at the entry."""
        return cls(float(np.linalg.norm(prev_qd)), float(np.linalg.norm(succ_qd)), float(np.linalg.norm(prev_vel[:2])),
                   float(np.linalg.norm(succ_vel[:2])))


def features(kind: str, transition_s: float, d: float, pair: PairState) -> np.ndarray:
    """The model's inputs (``FEATURES`` order) for one transition: ``kind`` (cut, blend, seam, bridge, or a
    baseline's decision name), its seconds of synthetic reference (cut: 0; a bridge: in, standing and out),
    the pair's d, and the pair's speeds. Each kind has its own duration term (log seconds): a short seam
    pulls hard and a long bridge holds the robot in synthetic motion, so length acts differently per kind."""
    k = KIND_OF[kind]
    lt = math.log(max(float(transition_s), 0.02))
    return np.array([k == "cut", k == "blend", k == "bridge", lt if k == "seam" else 0.0, lt if k == "blend" else 0.0,
                     lt if k == "bridge" else 0.0, d, d * (k == "cut"), pair.joint_speed_exit, pair.joint_speed_entry,
                     pair.root_speed_exit, pair.root_speed_entry], dtype=float)


@dataclass(frozen=True)
class FeasibilityModel(JsonRecord, order=("version", "features"), coerce="read"):
    """A fitted logistic model: P(fall) = sigmoid(intercept + coef . (x - mean) / scale).

    Its document names the features too (``FEATURES``), so that a model fitted on others is refused.
    """

    version: str = field(metadata=codec(decode=str))
    trackers: tuple[str, ...]  # the trackers its records came from
    intercept: float
    coef: tuple[float, ...]
    mean: tuple[float, ...]
    scale: tuple[float, ...]
    card: Mapping[str, Any] = field(metadata=codec(missing={}))
    # per kind (cut, blend, seam, bridge): [shortest, longest] seconds of synthetic reference in its records;
    # empty in a model written before supports were recorded, which then offers every option
    support: Mapping[str, tuple[float, float]] = field(default_factory=dict, metadata=codec(omit="empty"))

    @property
    def features(self) -> tuple[str, ...]:
        return FEATURES

    def covers(self, conditions: str, tracker: str) -> bool:
        """Whether the model was fitted for this execution: perturbed conditions, one of its trackers."""
        return conditions != "nominal" and tracker in self.trackers

    def risk(self, x: np.ndarray) -> float:
        z = self.intercept + float(np.dot(self.coef, (x - np.asarray(self.mean)) / np.asarray(self.scale)))
        return 1.0 / (1.0 + math.exp(-z)) if z > -700 else 0.0

    def offers(self, kind: str, transition_s: float) -> bool:
        """Whether an option of ``kind`` lasting ``transition_s`` lies inside the records the model was fitted
        on (every option, for a model without a recorded support)."""
        if not self.support:
            return True
        span = self.support.get(KIND_OF[kind])
        return span is not None and span[0] - SUPPORT_SLACK_S <= transition_s <= span[1] + SUPPORT_SLACK_S

    def source(self, conditions: str, tracker: str) -> str:
        return f"{self.version}:perturbed({conditions}):{tracker}"

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Self:
        """The model of ``data``; a ``ValueError`` where its features are not this composer's."""
        if tuple(data["features"]) != FEATURES:
            raise ValueError(f"feasibility model {data.get('version')!r}: features {data['features']} are not "
                             f"this composer's {list(FEATURES)}; refit it")
        return super().from_dict(data)


def artifact_name(tracker: str) -> str:
    """The file name of ``tracker``'s model among the composer's models."""
    return ARTIFACT if tracker == "twist2" else f"transition_feasibility.{tracker}.json"


@cache
def shipped_models() -> tuple[FeasibilityModel, ...]:
    """Every model shipped with the composer, in file-name order (TWIST2's first)."""
    folder = files("skillmotion_composer").joinpath("models")
    if not folder.is_dir():
        return ()
    found = sorted((res for res in folder.iterdir() if fnmatch(res.name, ARTIFACT_GLOB)), key=lambda r: r.name)
    return tuple(FeasibilityModel.from_dict(json.loads(res.read_text())) for res in found)


def shipped_model(tracker: str = "twist2") -> FeasibilityModel | None:
    """The shipped model fitted on ``tracker``'s records (None where none is)."""
    return next((m for m in shipped_models() if tracker in m.trackers), None)


def model_for(conditions: str, tracker: str) -> FeasibilityModel | None:
    """The shipped model that prices ``tracker``'s transitions under ``conditions`` (None: the prior does)."""
    return next((m for m in shipped_models() if m.covers(conditions, tracker)), None)
