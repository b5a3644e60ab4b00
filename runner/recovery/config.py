"""The settings of a supervised episode's recovery, and the policy that holds them.

Four frozen dataclasses, each read from and written to records (``to_dict``/``from_dict``; an unknown
field or an unreadable value is a ``ValueError`` that names it): the fall predictor's thresholds
(:class:`PredictorConfig`), when a prediction becomes a takeover (:class:`ConfirmRule`), the rollout
that may confirm it (:class:`LookaheadConfig`) and the recovery controller's settings
(:class:`RecoveryConfig`); :class:`RecoveryPolicy` holds one of each. The measurements behind the
defaults are told where the settings act: ``skillmotion_runner.recovery.predict`` (thresholds,
confirmation, look-ahead) and ``skillmotion_runner.recovery.controllers`` (settling, LOCO, the choice).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Self

import numpy as np

from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_runner.config_fields import convert_fields
from skillmotion_runner.trackers.holosoma import LOCO_COMMAND_LIMIT, LOCO_STAND_EPS

RECOVERY_TRACKER = "holosoma-loco"
STRATEGIES = ("stand", "step")
CONTROLLERS = ("tracker", "loco", "auto")  # who recovers: the tracker in control settling, LOCO, or the choice
VELOCITY_SOURCES = ("com", "pelvis")
WARM_STARTS = ("none", "target", "pose")
PHASE_STARTS = ("fixed", "lead")
HANDBACK_MAX_ERROR_RAD = 0.1
"""Mean absolute joint error (rad) to the interrupted reference under which a stable robot is handed back
to its tracker without replanning: above the tracking error TWIST2 itself runs with (CHOREO's runs of
``bench long-horizon --perturb push --budget small`` average 0.057-0.081 rad), below the 0.12 rad a
robot LOCO caught from the shoved GMT walk stood at (replanned: tests/test_supervise.py)."""


@dataclass(frozen=True, kw_only=True)
class PredictorConfig:
    """Thresholds of the fall predictor (``skillmotion_runner.recovery.predict``, which says how they were
    calibrated)."""

    height_drop_m: float = 0.15
    ref_height_cap_m: float = 0.75  # the reference pelvis counts at most this high (a jump the robot skips is no fall)
    tilt_excess_rad: float = 0.45
    angmom: float = 8.0  # kg m^2/s, horizontal centroidal angular momentum beyond the reference's
    own_angmom_min: float = 3.0  # kg m^2/s: ... and the robot's own at least this (lagging a turning motion is no fall)
    angmom_tilt_excess_min: float = 0.0  # rad: ... and tilted at least this beyond the reference (more upright: no fall)
    joint_tilt_rad: float = 0.2  # together with joint_angmom
    joint_angmom: float = 5.0
    unsupported_s: float = 0.3
    persist_steps: int = 5

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> PredictorConfig:
        known = {k: (int if k == "persist_steps" else float) for k in cls.__dataclass_fields__}
        return cls(**convert_fields(doc, known, "fall predictor config"))


DEFAULT_PREDICTOR = PredictorConfig()


@dataclass(frozen=True, kw_only=True)
class ConfirmRule:
    """When a prediction becomes a takeover: at once (``by_condition`` False, ``hold_s`` 0); when the fall
    condition of ``skillmotion_runner.falls`` holds at the same step (``by_condition``); or once the prediction has
    been issued for ``hold_s`` (inf: never by time alone). The class default takes over only where the fall
    condition agrees (``skillmotion_runner.recovery.predict``: no held-out false alarm, and every confirmed rule
    measured caught the same, none); the policy's default is :data:`PREDICTOR_ONLY`."""

    by_condition: bool = True
    hold_s: float = float("inf")

    def to_dict(self) -> dict[str, Any]:
        return {"by_condition": self.by_condition, "hold_s": "inf" if np.isinf(self.hold_s) else self.hold_s}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> ConfirmRule:
        unknown = sorted(set(doc) - {"by_condition", "hold_s"})
        if unknown:
            raise ValueError(f"confirmation rule: unknown field {unknown[0]!r}")
        by = doc.get("by_condition", True)
        if not isinstance(by, bool):
            raise ValueError(f"confirmation rule: field 'by_condition' is {by!r}, not true or false")
        hold = float(doc.get("hold_s", float("inf")))
        if not hold >= 0:
            raise ValueError(f"confirmation rule: field 'hold_s' is {hold!r}, not a time >= 0")
        return cls(by_condition=by, hold_s=hold)

    def confirms(self, held_s: float, condition: bool) -> bool:
        """Whether a prediction issued ``held_s`` ago (0: issued now), with the fall condition present or
        not, is a takeover."""
        return held_s >= self.hold_s - 1e-9 or (self.by_condition and condition)


DEFAULT_CONFIRM = ConfirmRule()
PREDICTOR_ONLY = ConfirmRule(by_condition=False, hold_s=0.0)  # every prediction takes over


@dataclass(frozen=True, kw_only=True)
class LookaheadConfig:
    """The rollout that confirms a predicted fall (``skillmotion_runner.recovery.predict.look_ahead``);
    ``horizon_s`` 0 turns it off."""

    horizon_s: float = 0.0
    every_s: float = 0.1  # while a prediction holds and the last rollout stayed up, roll out again this often

    def __post_init__(self) -> None:
        if self.horizon_s < 0 or self.every_s <= 0:
            raise ValueError("look-ahead config: 'horizon_s' must be at least 0 and 'every_s' above 0")

    @property
    def enabled(self) -> bool:
        return self.horizon_s > 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> LookaheadConfig:
        return cls(**convert_fields(doc, dict.fromkeys(cls.__dataclass_fields__, float), "look-ahead config"))


NO_LOOKAHEAD = LookaheadConfig()


@dataclass(frozen=True, kw_only=True)
class RecoveryConfig:
    """When a recovering robot counts as stable, how long it may take, and how it is recovered meanwhile:
    settling (``skillmotion_runner.recovery.controllers.settle``) or LOCO commanded by a strategy
    (``skillmotion_runner.recovery.controllers.loco``, whose docstring says what each field does)."""

    controller: str = "tracker"  # "tracker": the tracker in control settles to a stand; "loco"; "auto": either
    settle_s: float = 0.8  # s, "tracker": the blend from the measured pose to the standing pose
    step_above_m_s: float = 0.6  # "auto": LOCO where the centre of mass drifts faster than this beyond the reference
    max_ang_speed: float = 0.5  # rad/s, pelvis
    max_lin_speed: float = 0.2  # m/s, pelvis
    max_tilt_rad: float = 0.2
    min_pelvis_z: float = 0.6  # m
    hold_s: float = 0.5
    timeout_s: float = 5.0
    strategy: str = "step"  # "stand": zero command; "step": walk along the measured velocity
    velocity_source: str = "com"  # "com": centre of mass; "pelvis": the floating base
    velocity_gain: float = 1.0  # command = gain x measured horizontal velocity (heading frame)
    max_speed: float = float(np.hypot(*LOCO_COMMAND_LIMIT[:2]))  # m/s, the command's norm at most (then LOCO's clip)
    yaw_gain: float = 1.0  # yaw-rate command = gain x measured yaw rate
    max_yaw_rate: float = float(LOCO_COMMAND_LIMIT[2])  # rad/s
    min_command: float = 0.1  # m/s or rad/s: a command below it is zero (LOCO stands under LOCO_STAND_EPS)
    stand_s: float = 0.0  # zero command this long after the takeover, then the strategy's
    filter_s: float = 0.1  # s, low-pass time constant of the measured velocities (0: none)
    decay_s: float = 1.0  # s, the command fades by exp(-t / decay_s) once stepping began (0: never)
    warm_start: str = "target"  # LOCO's last action at takeover: "none" (zero), "target" (the PD target then), "pose"
    phase_start: str = "fixed"  # LOCO's gait phase when a walk starts: "fixed" (its own, right foot first) or
    #                             "lead" (the foot on the side the body moves to first)
    phase_advance_rad: float = 0.0  # added to the starting phase: the first swing comes sooner (period 1 s)

    def __post_init__(self) -> None:
        for name, allowed in (("controller", CONTROLLERS), ("strategy", STRATEGIES), ("velocity_source", VELOCITY_SOURCES),
                              ("warm_start", WARM_STARTS), ("phase_start", PHASE_STARTS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"recovery config: field {name!r} is {getattr(self, name)!r}, not one of "
                                 + ", ".join(allowed))
        if self.min_command <= LOCO_STAND_EPS:
            raise ValueError(f"recovery config: field 'min_command' must exceed LOCO's standing threshold "
                             f"{LOCO_STAND_EPS} (a smaller command would not walk)")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> RecoveryConfig:
        known = {k: (str if f.type == "str" else float) for k, f in cls.__dataclass_fields__.items()}
        return cls(**convert_fields(doc, known, "recovery config"))


DEFAULT_RECOVERY = RecoveryConfig()


@dataclass(frozen=True, kw_only=True)
class RecoveryPolicy(JsonRecord):
    """How a supervised episode watches for falls and recovers; its record is the fields' (the record codec,
    ``skillmotion_io.core.records``), read strictly: an unknown field is an error."""

    predictor: PredictorConfig = DEFAULT_PREDICTOR
    recovery: RecoveryConfig = DEFAULT_RECOVERY
    confirm: ConfirmRule = PREDICTOR_ONLY  # when a prediction takes the robot from its tracker (at once)
    handback_max_error_rad: float = field(default=HANDBACK_MAX_ERROR_RAD,  # a stable robot this near resumes it
                                          metadata=codec(decode=float))
    lookahead: LookaheadConfig = NO_LOOKAHEAD  # a rollout on the nominal model confirms a takeover

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Self:
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"recovery policy: unknown field {unknown[0]!r}")
        return super().from_dict(data)


DEFAULT_POLICY = RecoveryPolicy()
