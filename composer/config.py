"""The composer's settings, with the defaults documented where they came from.

The boundary-mismatch scales are those of the calibration run in
../shared/notes/composition-calibration.md: d = mean((dq/0.3)^2) + mean((dqd/2)^2)
+ (dh/0.05)^2 + mean((dv/0.5)^2), whose median over real cross-clip boundaries
(delta = 4.8) split seams from bridges about evenly.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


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
    stand_label: str = "stand"


@dataclass(frozen=True, kw_only=True)
class ValidationBounds:
    """Hard gates on constructed seams and bridges (the motion layer's bounds)."""

    joint_acc: float = 1000.0  # rad/s^2
    limit_tolerance: float = 1e-3  # rad


@dataclass(frozen=True, kw_only=True)
class ComposerConfig:
    delta: float = 4.8  # d below this: a quintic seam; at or above: a standing bridge
    cost: CostConfig = CostConfig()
    seam: SeamConfig = SeamConfig()
    bridge: BridgeConfig = BridgeConfig()
    bounds: ValidationBounds = ValidationBounds()
    hermite_window_s: float = 0.5  # the fixed-window baseline
    fixed_seam_s: float = 0.5  # the stand-bridge baseline's quintics into and out of standing
    blend_s: float = 0.2  # motion matching's inertialization blend
    continuity: bool = True  # False: --no-continuity (weighted costs do not rank candidates)
    compatibility: bool = True  # False: --no-compatibility (static default entry)
    bridge_validation: bool = True  # False: --no-bridge-validation

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


DEFAULT_CONFIG = ComposerConfig()
DEFAULT_COST = CostConfig()
