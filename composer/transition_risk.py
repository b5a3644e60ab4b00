"""Choosing a boundary's transition by its estimated risk under the declared execution conditions.

The family of a boundary (``skillmotion_composer.transitions``) holds every baseline's kind of transition;
which is safest depends on what execution will meet. Nominally the benchmark records no
transition of any kind failing, so the CHOREO paper's rule (a quintic seam below delta, else a
standing bridge) stands. Under latency, weaker motors, pushes and noise, the records show the
tracker getting through a jump in its reference better than through a long interpolation that
no clip recorded. The prior model (``RiskConfig``) prices both: seconds of synthetic reference
weighted by the mismatch they bridge, and the jump the tracker must absorb when the reference
asks for more joint speed than the limit. ``choose`` keeps the paper's choice unless another
option is safer by more than the tolerance, and among equally safe ones takes the smoothest.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from skillmotion_composer.config import RiskConfig
from skillmotion_composer.transitions import TransitionOption, blend_frames

MODEL_VERSION = "prior-1"
NOMINAL = "nominal"


@dataclass(frozen=True)
class RiskEstimate:
    """One option's estimated probability of failing at the boundary, and where the estimate came from."""

    risk: float
    source: str


class PriorRiskModel:
    """The prior model of ``RiskConfig``: one coefficient pair for nominal, one for perturbed execution."""

    def __init__(self, cfg: RiskConfig, conditions: str, tracker: str) -> None:
        self.cfg, self.conditions, self.tracker = cfg, conditions, tracker
        perturbed = conditions != NOMINAL
        self.exposure = cfg.perturbed_exposure if perturbed else cfg.nominal_exposure
        self.switch = cfg.perturbed_switch if perturbed else cfg.nominal_switch
        self.source = f"{MODEL_VERSION}:{'perturbed' if perturbed else NOMINAL}({conditions}):{tracker}"

    def hazard(self, option: TransitionOption, stand_s: float = 0.0) -> float:
        synthetic = option.gap_d * option.exposure_s + self.cfg.standing_d_per_s * stand_s
        return self.exposure * synthetic + self.switch * option.gap_d * min(1.0, option.peak_speed)

    def estimate(self, option: TransitionOption, stand_s: float = 0.0) -> RiskEstimate:
        return RiskEstimate(1.0 - math.exp(-self.hazard(option, stand_s)), self.source)


def choose_option(options: Sequence[TransitionOption], risks: Sequence[float], preferred: int, tolerance: float,
                  least_risk: bool = False, second: int | None = None,
                  offered: Sequence[bool] | None = None) -> int:
    """The index of the option to use: among those that pass validation, and the ``preferred`` one (the
    CHOREO paper's choice, its least-violating candidate when nothing passed), the ones within ``tolerance``
    of the least risk count as equally safe. Of those: the preferred one if present; else ``second`` (where
    the paper bridged, the seam its rule gives the pair) if present; else, when a fitted model ranks them
    (``least_risk``), the least risky, or, under the prior, which only prices, the one asking the lowest peak
    joint speed. Ties: the earlier. Options ``offered`` marks False (outside a fitted model's support) are
    left out, unless preferred or ``second`` (which still has to pass validation)."""
    usable = [i for i, o in enumerate(options)
              if i == preferred or (o.ok and (i == second or offered is None or offered[i]))]
    least = min(risks[i] for i in usable)
    safe = [i for i in usable if risks[i] <= least + tolerance]
    if preferred in safe:
        return preferred
    if second is not None and second in safe:
        return second
    if least_risk:
        return min(safe, key=lambda i: (risks[i], options[i].peak_speed, i))
    return min(safe, key=lambda i: (options[i].peak_speed, i))


def option_seconds(option: TransitionOption, stand_s: float, fps: float) -> float:
    """Seconds of reference the option replaces with synthetic motion: none for a cut, a blend's six
    half-lives, a seam's length, a bridge's seam in, standing and seam out."""
    if option.kind == "blend":
        assert option.half_life_s is not None
        return blend_frames(option.half_life_s, fps) / fps
    if option.kind == "bridge":
        return float(sum(option.seam_s)) + stand_s
    return float(sum(option.seam_s))
