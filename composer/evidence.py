"""Controller compatibility: the execution evidence an asset carries for one tracker, as a cost.

The admission gate's physical check (``physical_trackability`` evidence, SPEC.md
"Execution evidence read by composers") executes each asset with a tracker from a
start frame and then leaves it into standing. What it measured says how hard the
asset is for that tracker: whether it passed, its mean and peak joint tracking error,
whether its exit was survivable, and where the rollout started. Ranking candidates by
the kinematic mismatch d alone chooses hard assets as readily as easy ones; this adds
what the tracker has shown it can follow. Where the composition is made for perturbed conditions
and the asset carries robustness evidence for them (``perturbed_trackability``, SPEC.md section 7.2),
the share of drawn perturbations the tracker fell in is charged too: under pushes and latency some
assets of a label are far harder to get through than others.

Routing (the CHOREO paper's k_i per skill) reads the same evidence for several trackers and
gives each asset to the one that has shown it follows the asset best (:func:`route`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from skillmotion_composer.clip import Clip, exits_up_to
from skillmotion_composer.config import EvidenceConfig
from skillmotion_io.ingest.admission import RAN, TRACKABILITY_CHECK
from skillmotion_io.ingest.robustness import survival
from skillmotion_io.model.boundary import BoundaryPair
from skillmotion_io.model.execution import ExecutionDescriptor

CHECK = TRACKABILITY_CHECK
RESULTS = RAN  # a "skip" is no evidence


class Described(Protocol):
    """What evidence is read from: an asset, or a clip known by its index entry (frames unread)."""

    @property
    def execution(self) -> ExecutionDescriptor: ...

    @property
    def boundary(self) -> BoundaryPair: ...


@dataclass(frozen=True)
class ExecutionEvidence:
    """What the gate measured for one asset and one tracker (None: not measured)."""

    tracker: str
    result: str | None  # pass | warn | fail; None: no evidence for this tracker
    mean_joint_error: float | None
    peak_joint_error: float | None
    exit_feasible: bool | None
    start_frames: tuple[int, ...]
    exits_recorded: bool = False  # the entry records this tracker's own exits (latest_feasible_exit_frame)
    latest_feasible_exit: int | None = None  # ... the latest exit frame leaving survived from (None: none)
    # the share of drawn perturbations of the declared conditions the tracker got through the asset (SPEC.md 7.2;
    # None: nominal conditions, or no such evidence)
    survival: float | None = None

    @classmethod
    def of(cls, asset: Described, tracker: str, conditions: str = "nominal") -> ExecutionEvidence:
        """The asset's latest gate evidence for ``tracker``, with its robustness under ``conditions``."""
        robust = survival(asset.execution.admission.evidence, tracker, conditions) if conditions != "nominal" else None
        found: Any = None
        for ev in asset.execution.admission.evidence:
            if ev.check == CHECK and ev.result in RESULTS and ev.measured.get("tracker") == tracker:
                found = ev  # the latest evidence for this tracker wins
        if found is None:
            return cls(tracker, None, None, None, None, (), survival=robust)
        m = found.measured
        feas = asset.boundary.exit.feasibility
        exit_ok = feas.feasible if feas is not None and feas.tracker == tracker else None
        start = m.get("start_frames", m.get("start_frame", 0))
        starts = tuple(int(f) for f in (start if isinstance(start, (list, tuple)) else [start]))
        recorded = "latest_feasible_exit_frame" in m
        latest = m.get("latest_feasible_exit_frame")
        return cls(tracker, str(found.result), _float(m.get("mean_joint_error")), _float(m.get("peak_joint_error")),
                   exit_ok, starts, recorded, None if latest is None else int(latest), robust)


def feasible_exits(clip: Clip, ev: ExecutionEvidence) -> tuple[int, ...]:
    """The exit candidates of ``clip`` that the tracker executing it (``ev``'s) may be spliced out of: its
    own exit check where its evidence records one, else ``boundary.exit.feasibility`` (SPEC.md 7.1)."""
    if ev.exits_recorded:
        return exits_up_to(clip.boundary.exit.candidates, ev.latest_feasible_exit)
    return clip.exit_frames


def _float(v: Any) -> float | None:
    try:
        return None if v is None else float(v)
    except (TypeError, ValueError):
        return None


def predicted_error(clip: Clip, cfg: EvidenceConfig) -> float:
    """A kinematic prior for the mean joint tracking error, for assets never executed with the tracker:
    fast joints and fast vertical root motion (jumps, drops) are what trackers follow worst."""
    joint_speed, vertical_speed = (float(v) for v in clip.profile.speed_p95)  # the boundary profile's
    return cfg.prior_intercept + cfg.prior_joint_speed * joint_speed + cfg.prior_vertical_speed * vertical_speed


def asset_penalty(ev: ExecutionEvidence, cfg: EvidenceConfig, predicted: float | None = None) -> dict[str, float]:
    """The asset's part of the penalty, by term (zeros omitted); ``predicted``: the kinematic prior's
    error, used only where there is no evidence."""
    terms: dict[str, float] = {}
    if ev.survival is not None and ev.survival < 1.0:
        terms["perturbed_falls"] = cfg.perturbed_falls * (1.0 - ev.survival)
    if ev.result is None:
        terms["missing"] = cfg.missing
        if predicted is not None and predicted > cfg.prior_ref:
            terms["predicted_error"] = cfg.w_prior * (predicted - cfg.prior_ref) / cfg.prior_scale
        return terms
    if ev.result == "fail":
        terms["failed"] = cfg.failed
    if ev.exit_feasible is False or ev.result == "warn":
        terms["exit_infeasible"] = cfg.exit_infeasible
    if ev.mean_joint_error is not None and ev.mean_joint_error > cfg.mean_ref:
        terms["mean_error"] = cfg.w_mean * (ev.mean_joint_error - cfg.mean_ref) / cfg.mean_scale
    if ev.peak_joint_error is not None and ev.peak_joint_error > cfg.peak_ref:
        terms["peak_error"] = cfg.w_peak * (ev.peak_joint_error - cfg.peak_ref) / cfg.peak_scale
    return terms


def offstart_penalty(ev: ExecutionEvidence, frame: int, fps: float, cfg: EvidenceConfig) -> float:
    """Entering away from every frame a check started from is less proven (no evidence: from frame 0)."""
    return float(offstart_penalties(ev, np.array([frame]), fps, cfg)[0])


def offstart_penalties(ev: ExecutionEvidence, frames: np.ndarray, fps: float, cfg: EvidenceConfig) -> np.ndarray:
    """:func:`offstart_penalty` at each of ``frames`` (integer frame indices), at once."""
    starts = np.asarray(ev.start_frames or (0,), dtype=np.int64)
    gap = np.abs(np.asarray(frames, dtype=np.int64)[:, None] - starts[None, :]).min(axis=1)
    return cfg.w_offstart * gap / fps / 0.5


def route(asset: Described, trackers: tuple[str, ...], cfg: EvidenceConfig,
          predicted: Callable[[], float], conditions: str = "nominal") -> tuple[ExecutionEvidence, dict[str, float]]:
    """The evidence and asset penalty (by term) of the asset's best-evidenced tracker among ``trackers``:
    the lowest total penalty, ties to the earlier tracker. A tracker without evidence pays
    ``missing`` plus the kinematic prior ``predicted()`` (computed once, only when needed), so an
    unproven tracker never outranks one that passed with otherwise equal terms. Under perturbed
    ``conditions`` a tracker's robustness evidence for them adds its falls."""
    best: tuple[float, ExecutionEvidence, dict[str, float]] | None = None
    prior: float | None = None
    for name in trackers:
        ev = ExecutionEvidence.of(asset, name, conditions)
        if ev.result is None and prior is None:
            prior = predicted()
        terms = asset_penalty(ev, cfg, prior if ev.result is None else None)
        total = sum(terms.values())
        if best is None or total < best[0]:  # strict: a tie keeps the earlier tracker
            best = (total, ev, terms)
    assert best is not None, "routing needs at least one tracker"
    return best[1], best[2]
