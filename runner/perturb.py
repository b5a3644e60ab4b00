"""Perturbation profiles: what separates methods once nominal execution is saturated.

A ``PerturbationProfile`` names what is disturbed and by how much; a ``Perturbation`` is one
episode's draw of it, built from (profile, seed), so the same (task, seed) meets the same
disturbances whichever method composed its reference. It changes the episode's own copy of the
model once (the cached scene is never touched), pushes the pelvis through ``xfrc_applied``
before physics, adds noise to what the tracker observes (never to what is measured), and holds
the PD target back by whole control steps. Each applied perturbation becomes an ``Event``, so
the MCAP and Rerun logs show it.

Each component draws from its own child of the seed (``numpy.random.SeedSequence``), so the
push schedule of ``sim2real`` is that of ``push`` for the same seed, and a nominal episode
draws nothing: its record is exactly what it was before profiles existed.

Noise standard deviations (``noise``): 0.01 rad on joint positions and 0.1 rad/s on joint
velocities, the order of a G1 joint encoder's quantisation plus filtering lag at 50 Hz.
"""

from __future__ import annotations

import copy
import math
from collections import deque
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from skillmotion_runner.records import Event
from skillmotion_runner.scene import Scene
from skillmotion_runner.trackers.base import Proprio

PUSH_BODY = "pelvis"
NEVER = 2**62  # the step of a push that does not come
STREAM = 0x9E27  # the perturbation's entropy key, apart from the initial-noise generator's


@dataclass(frozen=True, kw_only=True)
class PerturbationProfile:
    """What one profile disturbs; zero or None switches a component off."""

    name: str
    description: str
    action_delay_steps: int = 0  # control steps between the tracker's target and the PD using it
    push_force_n: tuple[float, float] | None = None  # magnitude range of horizontal pelvis pushes
    push_duration_s: float = 0.1
    push_interval_s: tuple[float, float] = (2.0, 4.0)  # time from one push's start to the next
    push_direction_deg: float | None = None  # the pushes' direction in the world (None: drawn per push)
    push_count: int = 0  # pushes at most (0: no limit)
    joint_pos_noise_rad: float = 0.0  # std of Gaussian noise on observed joint positions
    joint_vel_noise_rad_s: float = 0.0  # std on observed joint velocities
    friction: tuple[float, float] | None = None  # sliding friction of every geom (so of every contact)
    mass_scale: float = 0.0  # each link's mass (and inertia) scaled by U(1 - x, 1 + x)
    motor_scale: float = 0.0  # each actuator's gains and force limit scaled by U(1 - x, 1 + x)

    @property
    def changes_model(self) -> bool:
        return self.friction is not None or self.mass_scale > 0 or self.motor_scale > 0

    @property
    def nominal(self) -> bool:
        return not (self.changes_model or self.action_delay_steps or self.push_force_n
                    or self.joint_pos_noise_rad or self.joint_vel_noise_rad_s)


NOMINAL = PerturbationProfile(name="nominal", description="no perturbation")
LATENCY = replace(NOMINAL, name="latency", description="one control step of action delay", action_delay_steps=1)
PUSH = replace(NOMINAL, name="push", description="horizontal pelvis pushes of 60-120 N for 0.1 s every 2-4 s, "
               "random direction", push_force_n=(60.0, 120.0))
NOISE = replace(NOMINAL, name="noise", description="Gaussian observation noise: joint positions 0.01 rad, "
                "joint velocities 0.1 rad/s", joint_pos_noise_rad=0.01, joint_vel_noise_rad_s=0.1)
DYNAMICS = replace(NOMINAL, name="dynamics", description="friction 0.5-1.2, link masses +-10 %, motor strength "
                   "(gains and force limits) +-10 %", friction=(0.5, 1.2), mass_scale=0.1, motor_scale=0.1)
SIM2REAL = replace(NOMINAL, name="sim2real", description="latency, push, noise and dynamics together",
                   action_delay_steps=LATENCY.action_delay_steps, push_force_n=PUSH.push_force_n,
                   joint_pos_noise_rad=NOISE.joint_pos_noise_rad, joint_vel_noise_rad_s=NOISE.joint_vel_noise_rad_s,
                   friction=DYNAMICS.friction, mass_scale=DYNAMICS.mass_scale, motor_scale=DYNAMICS.motor_scale)
SHOVE = replace(NOMINAL, name="shove", description="one 250 N pelvis push toward -x (world) for 0.2 s at 1 s "
                "(a fall on a forward walk that a recovery can catch)", push_force_n=(250.0, 250.0),
                push_duration_s=0.2, push_interval_s=(1.0, 1.0), push_direction_deg=180.0, push_count=1)
PROFILES: dict[str, PerturbationProfile] = {p.name: p for p in (NOMINAL, LATENCY, PUSH, NOISE, DYNAMICS, SIM2REAL,
                                                                 SHOVE)}


def perturbation_profile(name: str) -> PerturbationProfile:
    """The profile called ``name``; a usage error listing the profiles otherwise."""
    if name not in PROFILES:
        from skillmotion_io.core.errors import UsageError

        raise UsageError(f"unknown perturbation profile {name!r}; profiles: "
                         + "; ".join(f"{p.name} ({p.description})" for p in PROFILES.values()), field="perturb")
    return PROFILES[name]


class Perturbation:
    """One episode's perturbations. Call ``scene`` once, then per control step ``observe`` (what the
    tracker sees), ``target`` (the PD target applied) and ``before_physics`` (pushes, events)."""

    def __init__(self, profile: PerturbationProfile | str, seed: int, scene: Scene, control_dt: float) -> None:
        self.profile = perturbation_profile(profile) if isinstance(profile, str) else profile
        self.control_dt = control_dt
        dyn, push, noise = np.random.SeedSequence(entropy=seed, spawn_key=(STREAM,)).spawn(3)
        self._dyn_rng, self._push_rng, self._noise_rng = (np.random.default_rng(s) for s in (dyn, push, noise))
        self.friction: float | None = None
        self.mass_factor: np.ndarray | None = None
        self.motor_factor: np.ndarray | None = None  # per actuator; a spec change keeps it (routing.apply_spec)
        self._scene = self._perturbed(scene) if self.profile.changes_model else scene
        self._pending: list[Event] = self._model_events(scene) + self._steady_events()
        self._targets: deque[np.ndarray] = deque(maxlen=self.profile.action_delay_steps + 1)
        self._pelvis = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, PUSH_BODY)
        self._push_steps = max(1, round(self.profile.push_duration_s / control_dt))
        self._next_push = self._push_gap(0) if self.profile.push_force_n else None
        self._push_left = 0
        self._pushes = 0

    @property
    def scene(self) -> Scene:
        """The scene to simulate: the shared one, or a copy whose model carries the drawn dynamics."""
        return self._scene

    # ------------------------------------------------------------------ model (once, at the start)
    def _perturbed(self, scene: Scene) -> Scene:
        p, rng = self.profile, self._dyn_rng
        m = copy.copy(scene.model)  # MjModel's copy is deep: the cached scene keeps its own arrays
        self.friction = float(rng.uniform(*p.friction)) if p.friction else None
        self.mass_factor = rng.uniform(1 - p.mass_scale, 1 + p.mass_scale, m.nbody) if p.mass_scale else None
        self.motor_factor = rng.uniform(1 - p.motor_scale, 1 + p.motor_scale, m.nu) if p.motor_scale else None
        if self.friction is not None:
            m.geom_friction[:, 0] = self.friction  # MuJoCo takes the larger geom friction: set every geom's
        if self.mass_factor is not None:
            self.mass_factor[0] = 1.0  # the world body
            m.body_mass[:] *= self.mass_factor
            m.body_inertia[:] *= self.mass_factor[:, None]
        if self.motor_factor is not None:
            m.actuator_gainprm[:, 0] *= self.motor_factor
            m.actuator_biasprm[:, 1:3] *= self.motor_factor[:, None]
            m.actuator_forcerange[:] *= self.motor_factor[:, None]
        mujoco.mj_setConst(m, mujoco.MjData(m))  # subtree masses and the like follow the new masses
        return replace(scene, model=m)

    def _model_events(self, base: Scene) -> list[Event]:
        if not self.profile.changes_model:
            return []
        parts = []
        if self.friction is not None:
            parts.append(f"friction {self.friction:.3f}")
        if self.mass_factor is not None:
            f = self.mass_factor[1:]
            parts.append(f"link masses x{f.min():.3f}-{f.max():.3f} (total {base.model.body_mass.sum():.2f} -> "
                         f"{self._scene.model.body_mass.sum():.2f} kg)")
        if self.motor_factor is not None:
            parts.append(f"motor strength x{self.motor_factor.min():.3f}-{self.motor_factor.max():.3f}")
        return [Event(time=0.0, kind="perturbation", text="dynamics: " + ", ".join(parts))]

    def _steady_events(self) -> list[Event]:
        p, out = self.profile, []
        if p.action_delay_steps:
            out.append(Event(time=0.0, kind="perturbation",
                             text=f"latency: PD targets applied {p.action_delay_steps} control step(s) late"))
        if p.joint_pos_noise_rad or p.joint_vel_noise_rad_s:
            out.append(Event(time=0.0, kind="perturbation",
                             text=f"noise: observed joint positions +N(0, {p.joint_pos_noise_rad} rad), "
                                  f"velocities +N(0, {p.joint_vel_noise_rad_s} rad/s)"))
        return out

    def start_events(self) -> list[Event]:
        """The events of what was applied at the start (model changes, steady latency and noise)."""
        out, self._pending = self._pending, []
        return out

    # ------------------------------------------------------------------ per control step
    def observe(self, proprio: Proprio) -> Proprio:
        """What the tracker observes: ``proprio`` with the profile's joint noise (``proprio`` itself if none)."""
        p = self.profile
        if not (p.joint_pos_noise_rad or p.joint_vel_noise_rad_s):
            return proprio
        rng = self._noise_rng
        return replace(proprio, q=proprio.q + rng.normal(0.0, p.joint_pos_noise_rad, proprio.q.shape),
                       qd=proprio.qd + rng.normal(0.0, p.joint_vel_noise_rad_s, proprio.qd.shape))

    def target(self, target: np.ndarray) -> np.ndarray:
        """The PD target to apply now: the one ``action_delay_steps`` steps old (the first one until then)."""
        if not self.profile.action_delay_steps:
            return target
        if not self._targets:
            self._targets.extend([np.array(target)] * self.profile.action_delay_steps)
        self._targets.append(np.array(target))
        return self._targets[0]

    def _push_gap(self, step: int) -> int:
        lo, hi = self.profile.push_interval_s
        return step + math.ceil(self._push_rng.uniform(lo, hi) / self.control_dt - 1e-9)

    def before_physics(self, d: mujoco.MjData, step: int) -> list[Event]:
        """Set or clear the pelvis push for control step ``step``; the events of what is applied from
        now: at the first call the start events too (the loggers are open by then)."""
        events = self.start_events()
        if self._next_push is None:
            return events
        if step >= self._next_push:
            lo, hi = self.profile.push_force_n or (0.0, 0.0)
            force = float(self._push_rng.uniform(lo, hi))
            angle = float(self._push_rng.uniform(0.0, 2 * math.pi))
            if self.profile.push_direction_deg is not None:
                angle = math.radians(self.profile.push_direction_deg)
            d.xfrc_applied[self._pelvis, :] = 0.0
            d.xfrc_applied[self._pelvis, 0:2] = force * math.cos(angle), force * math.sin(angle)
            self._push_left = self._push_steps
            self._pushes += 1
            last = self.profile.push_count and self._pushes >= self.profile.push_count
            self._next_push = NEVER if last else self._push_gap(step)
            events.append(Event(time=step * self.control_dt, kind="push",
                                text=f"pelvis push {force:.1f} N toward {math.degrees(angle):.0f} deg for "
                                     f"{self._push_steps * self.control_dt:.2f} s"))
        elif self._push_left == 0:
            d.xfrc_applied[self._pelvis, :] = 0.0
        self._push_left = max(self._push_left - 1, 0)
        return events
