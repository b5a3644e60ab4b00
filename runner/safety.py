"""Hardware-safety measures of the executed robot, per segment and over each segment's entry.

A transition that the tracker survives in simulation can still be one a real G1 should not be
asked to make: joints near their velocity limit, motors pinned at their torque limit, a foot
sliding while it bears weight. ``SafetyMeter`` accumulates these per control step for every
segment (whole, and its first ``ENTRY_STEPS`` steps: the switch into it), so that a boundary's
measure is its transition segments merged with the entry of the skill after it (the same window
as the executed joint jump, ``SegmentOutcome.dq_max`` and ``entry_dq``).

Foot slip is the horizontal speed of a foot on the floor at its contact points: per foot in
contact at this control step and the one before (a landing foot still carries its swing speed),
the slowest of its contact points (a foot rolling over its toe or heel keeps the points
on that edge still; one sliding moves them all), then the faster foot. The velocities are
MuJoCo's ``cvel`` after the control step, i.e. at the start of its last physics step.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_runner.g1_constants import FOOT_BODIES, JOINT_NAMES, PROFILE

if TYPE_CHECKING:
    from skillmotion_runner.scene import Scene

SATURATION_FRACTION = 0.999  # a motor at this fraction of its force limit is saturated (as the episode record)


@dataclass(frozen=True, kw_only=True)
class SafetyMetrics:
    steps: int  # control steps measured
    peak_speed_frac: float  # largest |joint velocity| / the joint's velocity limit
    peak_speed_joint: str  # the joint it happened at
    saturation_s: float  # time with at least one motor at its force limit
    peak_torque: float  # N m, largest |joint torque|
    peak_torque_frac: float  # the largest |torque| / force limit over joints
    foot_slip: float | None  # m/s, largest horizontal speed of a foot in contact; None: no foot was down

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None) -> SafetyMetrics | None:
        return None if d is None else cls(**{k: d[k] for k in cls.__dataclass_fields__})

    @staticmethod
    def merge(parts: list[SafetyMetrics | None]) -> SafetyMetrics | None:
        """The metrics of the union of the windows: peaks are maxima, time adds up."""
        ps = [p for p in parts if p is not None and p.steps]
        if not ps:
            return None
        fast = max(ps, key=lambda p: p.peak_speed_frac)
        slips = [p.foot_slip for p in ps if p.foot_slip is not None]
        return SafetyMetrics(steps=sum(p.steps for p in ps), peak_speed_frac=fast.peak_speed_frac,
                             peak_speed_joint=fast.peak_speed_joint, saturation_s=sum(p.saturation_s for p in ps),
                             peak_torque=max(p.peak_torque for p in ps),
                             peak_torque_frac=max(p.peak_torque_frac for p in ps),
                             foot_slip=max(slips) if slips else None)


class _Window:
    __slots__ = ("steps", "speed", "speed_joint", "saturated", "torque", "torque_frac", "slip")

    def __init__(self) -> None:
        self.steps = self.saturated = 0
        self.speed = self.torque = self.torque_frac = 0.0
        self.speed_joint = -1
        self.slip: float | None = None

    def add(self, frac: np.ndarray, saturated: bool, torque: float, torque_frac: float, slip: float | None) -> None:
        self.steps += 1
        j = int(frac.argmax())
        if frac[j] > self.speed or self.speed_joint < 0:
            self.speed, self.speed_joint = float(frac[j]), j
        self.saturated += saturated
        self.torque = max(self.torque, torque)
        self.torque_frac = max(self.torque_frac, torque_frac)
        if slip is not None:
            self.slip = slip if self.slip is None else max(self.slip, slip)


class SafetyMeter:
    """Per-segment accumulation over one episode (``update`` after every control step)."""

    def __init__(self, n_segments: int, model: mujoco.MjModel, floor_geom: int, joint_names: tuple[str, ...],
                 joint_dof: np.ndarray, feet: np.ndarray, velocity_limit: np.ndarray, force_limit: np.ndarray,
                 control_dt: float) -> None:
        self.model, self.floor = model, floor_geom
        self.joint_names = joint_names
        self.joint_dof = joint_dof
        self.feet = feet  # body ids of the left and right foot links
        self._vel = np.zeros(6)
        self._down_before = np.zeros(2, dtype=bool)
        self.velocity_limit = np.asarray(velocity_limit, dtype=np.float64)
        self.force_limit = np.asarray(force_limit, dtype=np.float64)
        self.dt = control_dt
        self._whole = [_Window() for _ in range(n_segments)]
        self._entry = [_Window() for _ in range(n_segments)]

    @classmethod
    def for_scene(cls, scene: Scene, n_segments: int, control_dt: float) -> SafetyMeter:
        """A meter for ``scene``'s model: the G1 profile's velocity limits, the actuators' force limits
        (a view of the episode's model's, so a perturbed motor strength is measured against its own limit
        and, after a hand-over rewrote them in place, the limits of the spec in control)."""
        m = scene.model
        feet = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in FOOT_BODIES])
        return cls(n_segments, m, scene.floor_geom, JOINT_NAMES, scene.joint_dof, feet,
                   get_profile(PROFILE).velocity_limits, m.actuator_forcerange[:, 1], control_dt)

    def update(self, segment: int, entering: bool, d: mujoco.MjData, contacts: np.ndarray) -> None:
        """The state after one control step (``d``) and the feet's floor contact (left, right: 0/1);
        ``entering``: the step is among the segment's first ENTRY_STEPS."""
        frac = np.abs(d.qvel[self.joint_dof]) / self.velocity_limit
        tau = np.abs(d.actuator_force)
        saturated = bool((tau >= SATURATION_FRACTION * self.force_limit).any())
        down = np.asarray(contacts) > 0
        steady = down & self._down_before  # a landing foot carries its swing speed into its first contact
        self._down_before = down
        slip = self._slip(d, steady) if steady.any() else None
        values = (frac, saturated, float(tau.max()), float((tau / self.force_limit).max()), slip)
        self._whole[segment].add(*values)
        if entering:
            self._entry[segment].add(*values)

    def _slip(self, d: mujoco.MjData, steady: np.ndarray) -> float | None:
        """The faster foot's slowest contact point's horizontal speed (m/s), over the feet that were
        down at the previous control step too (``steady``); None when none is."""
        geoms, body_of = d.contact.geom[:d.ncon], self.model.geom_bodyid
        other = np.where(geoms[:, 0] == self.floor, geoms[:, 1], np.where(geoms[:, 1] == self.floor, geoms[:, 0], -1))
        out = None
        for body in self.feet[steady]:
            on = (other >= 0) & (body_of[np.maximum(other, 0)] == body)
            if not on.any():
                continue
            mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_BODY, int(body), self._vel, 0)
            w, v = self._vel[:3], self._vel[3:]
            point_v = v + np.cross(w, d.contact.pos[:d.ncon][on] - d.xipos[body])  # cvel is about the COM
            speed = float(np.linalg.norm(point_v[:, :2], axis=1).min())
            out = speed if out is None else max(out, speed)
        return out

    def _metrics(self, w: _Window) -> SafetyMetrics | None:
        if not w.steps:
            return None
        return SafetyMetrics(steps=w.steps, peak_speed_frac=w.speed, peak_speed_joint=self.joint_names[w.speed_joint],
                             saturation_s=w.saturated * self.dt, peak_torque=w.torque, peak_torque_frac=w.torque_frac,
                             foot_slip=w.slip)

    def segment(self, i: int) -> SafetyMetrics | None:
        return self._metrics(self._whole[i])

    def entry(self, i: int) -> SafetyMetrics | None:
        return self._metrics(self._entry[i])
