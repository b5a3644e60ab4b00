"""The composer's settings, with the defaults documented where they came from.

The boundary-mismatch scales come from a calibration run that composed 123 real clip
segments (asap, gmt, twist2, kimodo; 2.5-5 s each) into 40 seeded sequences and ran
them through TWIST2: d = mean((dq/0.3)^2) + mean((dqd/2)^2) + (dh/0.05)^2
+ mean((dv/0.5)^2), root velocity in the heading frame. The median d over those real
boundaries, delta = 4.8, bridged 49 % of them, splitting seams from bridges about evenly.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import Any

from skillmotion_io.motion.standing import STANDING_LABEL


@dataclass(frozen=True, kw_only=True)
class CostConfig:
    """d = sum_nu w_nu / (m_nu sigma_nu^2) ||dy_nu||^2 + w_c E_c (m: n joints, n, 1, 3)."""

    w_q: float = 1.0
    w_qd: float = 1.0
    w_h: float = 1.0
    w_v: float = 1.0
    w_c: float = 1.0
    sigma_q: float = 0.3  # rad
    sigma_qd: float = 2.0  # rad/s
    sigma_h: float = 0.05  # m
    sigma_v: float = 0.5  # m/s


@dataclass(frozen=True, kw_only=True)
class SeamConfig:
    """Seam duration grows with the gap: long enough that the quintic's peak speed (1.875 x gap / dt)
    stays under the speed bounds, within [min_s, max_s]."""

    min_s: float = 0.5  # the calibration's seam length; longer when the gap asks for it
    max_s: float = 1.5
    joint_speed: float = 3.0  # rad/s peak joint speed a seam may ask for
    height_speed: float = 0.4  # m/s peak vertical root speed
    planar_speed: float = 1.0  # m/s extra planar root speed


@dataclass(frozen=True, kw_only=True)
class BridgeConfig:
    stand_s: float = 1.0  # seconds of standing inside a bridge
    stand_label: str = STANDING_LABEL  # the label of the library's standing asset


@dataclass(frozen=True, kw_only=True)
class ValidationBounds:
    """Hard gates on constructed seams and bridges (the motion layer's bounds)."""

    joint_acc: float = 1000.0  # rad/s^2
    limit_tolerance: float = 1e-3  # rad


@dataclass(frozen=True, kw_only=True)
class EvidenceConfig:
    """Controller compatibility: how the execution evidence recorded for the configured tracker
    enters the ranking of (exit, asset, entry) candidates, in units of d (delta = 4.8).

    The penalty of entering asset A at frame b is
        missing                                    if A has no trackability evidence for the tracker,
        failed                                     if that evidence failed (such assets are normally quarantined),
      + exit_infeasible                            if leaving A at its last frame was not survivable,
      + w_mean * max(0, mean_err - mean_ref) / mean_scale
      + w_peak * max(0, peak_err - peak_ref) / peak_scale
      + w_offstart * (seconds between b and the nearest frame a check started from) / 0.5 s
      + perturbed_falls * (share of draws the tracker fell in)   under perturbed conditions, where A carries
                                                                 robustness evidence for them (SPEC.md 7.2).
    The references are TWIST2's typical figures on admitted clips (mean joint error about
    0.07 rad): a typical asset pays nothing, a hard one pays about a delta.

    An asset without evidence pays ``missing`` plus a kinematic prior,
        w_prior * max(0, e_hat - prior_ref) / prior_scale,
        e_hat = prior_intercept + prior_joint_speed * (95th percentile of the mean joint speed, rad/s)
                + prior_vertical_speed * (95th percentile of the root's vertical speed, m/s),
    a least-squares fit of TWIST2's measured mean joint error on 500 gated motion-library assets
    (correlation 0.6), so that unproven hard variants (a level-5 jump, a fast dance) rank below easy ones.
    """

    missing: float = 1.0
    failed: float = 10.0
    # an asset the tracker fell in under every draw of the declared conditions pays as one that failed the gate
    perturbed_falls: float = 10.0
    exit_infeasible: float = 1.0
    w_mean: float = 1.0
    mean_ref: float = 0.08  # rad
    mean_scale: float = 0.02  # rad
    w_peak: float = 0.5
    peak_ref: float = 0.25  # rad
    peak_scale: float = 0.15  # rad
    w_offstart: float = 0.5
    w_prior: float = 1.0
    prior_ref: float = 0.05  # rad
    prior_scale: float = 0.01  # rad
    prior_intercept: float = 0.052  # rad
    prior_joint_speed: float = 0.015  # rad per rad/s
    prior_vertical_speed: float = 0.012  # rad per m/s


@dataclass(frozen=True, kw_only=True)
class EntryConfig:
    """Which frames state-conditioned entry may enter: supported ones (a foot in contact, moderate
    root and joint speeds), unless the exit state is itself unsupported (a flight into a flight)."""

    contact: float = 0.5  # a foot counts as in contact at or above this (where its confidence > 0)
    max_vertical_speed: float = 0.6  # m/s of the root
    max_root_speed: float = 2.5  # m/s
    max_joint_speed: float = 2.0  # rad/s, mean over joints


@dataclass(frozen=True, kw_only=True)
class SearchConfig:
    """How many candidates a CHOREO boundary builds and checks (vectorised)."""

    seam_candidates: int = 256  # best-ranked (exit, asset, entry) pairs whose seams are built and checked
    bridge_candidates: int = 32
    stretch: tuple[float, ...] = (1.0, 1.5, 2.0)  # seam durations tried, as factors of the nominal one
    saturation_knee: float = 0.05  # rad: seams bend towards a joint stop instead of crossing it


@dataclass(frozen=True, kw_only=True)
class VerifyConfig:
    """Simulation check of candidates (``skillmotion_composer.transition_verifier``): off unless ``candidates`` > 0 and a
    verifier is given. Runs when the best candidate's successor has no evidence for the tracker,
    or the runner-up scores within ``margin`` of it."""

    candidates: int = 0  # distinct successor assets executed per boundary, best first
    draws: int = 0  # under perturbed conditions: the family's least risky options executed under this many draws
    options: int = 3  # how many of the family's options those draws check (least risky first)
    margin: float = 1.0
    lead_s: float = 1.0  # of the predecessor before the splice
    follow_s: float = 1.0  # of the successor after the entry


@dataclass(frozen=True, kw_only=True)
class RoutingConfig:
    """Tracker-aware routing (the CHOREO paper's k_i): which tracker executes each skill.

    With ``trackers`` empty (the default) one tracker, ``ComposerConfig.tracker``, runs the whole
    sequence and the segment table names none. Otherwise each asset goes to its best-evidenced
    tracker among ``trackers``: the one with the lowest asset penalty (``EvidenceConfig``; a
    tracker without evidence pays ``missing`` plus the kinematic prior, as for a single
    tracker), ties to the earlier one in ``trackers``. Candidates are then ranked by their chosen
    tracker's evidence, and each segment records its tracker; seams, bridges and blends take the
    incoming skill's (``SPEC.md`` section 5).
    """

    trackers: tuple[str, ...] = ()


@dataclass(frozen=True, kw_only=True)
class FamilyConfig:
    """The transition family CHOREO chooses from at each boundary (``skillmotion_composer.transitions``): a cut,
    inertialization blends of these half-lives, quintic seams of the shortest duration the joint
    limits allow times each factor (up to the longest seam the CHOREO rule may stretch to), and
    the standing bridge."""

    half_lives_s: tuple[float, ...] = (0.05, 0.1, 0.2)
    seam_factors: tuple[float, ...] = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)


@dataclass(frozen=True, kw_only=True)
class RiskConfig:
    """The prior transition-risk model (``skillmotion_composer.transition_risk``): per boundary,
        hazard = exposure * sum(d x seconds of synthetic reference) + switch * d * min(1, peak speed fraction),
        risk = 1 - exp(-hazard),
    with one coefficient pair for nominal execution and one for perturbed execution (any of the
    runner's perturbation profiles). The perturbed pair is read off the fixed-asset sim2real run
    with TWIST2, trial seeds 0-2: CHOREO's standing bridges (d >= delta, about 2.5 s of synthetic
    reference) failed 11 of 154, its seams 2 of 1,402, and direct switching's cuts none of 1,566
    (d of a few units), so exposure ~ 0.07 / (8 x 2.5 s) and switch ~ 0.001 / 5. Nominally no
    transition kind failed (CHOREO's 55 bridges, every method's boundary hazard 0), so both are 0
    and the CHOREO paper's own rule decides. Options within ``tolerance`` of the least risk count
    as equally safe: the paper's choice is kept when it is among them, else the one asking the
    lowest peak joint speed (the smoothest). The tolerance is what those records can resolve: the
    95 % Wilson upper bound of no failure in 1,566 boundaries is 0.25 %.

    With ``fitted`` (the default), perturbed execution by a tracker the shipped feasibility model covers
    (``skillmotion_composer.feasibility``, fitted on recorded boundaries) is priced by that model instead, and
    when the paper's choice is not among the equally safe options the least risky of them is taken."""

    nominal_exposure: float = 0.0
    nominal_switch: float = 0.0
    perturbed_exposure: float = 0.0035  # per (unit of d x second)
    perturbed_switch: float = 0.0002  # per unit of d at full joint speed
    standing_d_per_s: float = 1.0  # a bridge's standing counts as this much d per second of synthetic reference
    tolerance: float = 0.0025  # risk differences under this are not told apart (0.25 percentage point)
    fitted: bool = True  # under perturbed conditions, the fitted feasibility model where it covers the tracker


@dataclass(frozen=True, kw_only=True)
class ComposerConfig:
    delta: float = 4.8  # d below this: a quintic seam; at or above: a standing bridge
    cost: CostConfig = CostConfig()
    seam: SeamConfig = SeamConfig()
    bridge: BridgeConfig = BridgeConfig()
    bounds: ValidationBounds = ValidationBounds()
    evidence: EvidenceConfig = EvidenceConfig()
    entry: EntryConfig = EntryConfig()
    search: SearchConfig = SearchConfig()
    verify: VerifyConfig = VerifyConfig()
    family: FamilyConfig = FamilyConfig()
    risk: RiskConfig = RiskConfig()
    conditions: str = "nominal"  # what execution will meet: nominal, or one of the runner's perturbation profiles
    tracker: str = "twist2"  # the tracker whose execution evidence ranks candidates (without routing)
    routing: RoutingConfig = RoutingConfig()
    hermite_window_s: float = 0.5  # the fixed-window baseline
    fixed_seam_s: float = 0.5  # the stand-bridge baseline's quintics into and out of standing
    blend_s: float = 0.2  # motion matching's inertialization blend
    continuity: bool = True  # False: --no-continuity (weighted costs do not rank candidates)
    compatibility: bool = True  # False: --no-compatibility (static default entry)
    bridge_validation: bool = True  # False: --no-bridge-validation

    def to_dict(self) -> dict[str, Any]:
        out = json.loads(json.dumps(asdict(self)))  # JSON types (tuples as lists), as stored
        if not self.routing.trackers:
            del out["routing"]  # one tracker: stored as before routing existed
        return out

    @property
    def trackers(self) -> tuple[str, ...]:
        """The trackers skills may be routed to, in order of preference on ties."""
        return self.routing.trackers or (self.tracker,)


DEFAULT_CONFIG = ComposerConfig()
DEFAULT_COST = CostConfig()
