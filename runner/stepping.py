"""The one simulation stepping core: an episode as a state machine a driver advances step by step.

Every execution (``run_episode``, the batch driver, RL-policy rollouts, the trackability
check, the speed benchmark) steps through :class:`Episode`:

    ep = Episode(reference, spec, config, observer=...)
    tracker.reset(reference, ep.proprio)
    while not ep.done:
        ep.apply(*tracker.act(ep.t, ep.proprio))   # PD targets (or the kinematic state)
        if ep.needs_physics:
            ep.physics()                           # mj_step x decimation; a batch driver may run
        ep.after_physics()                         # many of these at once (mj_step releases the GIL)
    record = ep.finish()

The split exists so that a driver can hold N episodes and run the policy and the physics
for all of them together; the per-episode judgement (divergence, contacts, falls) and what
is recorded stay here, identical whichever driver advances the episode. NaN or diverging
physics ends an episode as a failure with its reason, never an exception. Falls are judged
against the reference (``skillmotion_runner.falls``); a reference without ``lowest_z`` (a command
schedule) has every contact count.
"""

from __future__ import annotations

from functools import partial
from typing import Any, Protocol

import mujoco
import numpy as np

from skillmotion_io.kinematics import CollisionGeometry
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.falls import FallDetector, Touch
from skillmotion_runner.g1_constants import BRIEF_CONTACT_BODIES, FOOT_BODIES, FOOT_CONTACT_BODIES
from skillmotion_runner.perturb import Perturbation
from skillmotion_runner.records import Event
from skillmotion_runner.reference import RefState
from skillmotion_runner.scene import Scene, build_scene
from skillmotion_runner.trackers.base import Proprio, TrackerSpec

INITIAL_CLEARANCE_M = 0.001  # the lowest collision geometry starts this far above the floor
MAX_JOINT_SPEED = 100.0  # rad/s (m/s for the root): beyond this the simulation has diverged
# MuJoCo resets the state by itself when it meets a bad qacc, qpos, qvel or ctrl, and only counts a
# warning: without looking at these counters a diverged episode would carry on from qpos0.
DIVERGENCE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                       mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADCTRL)
WARNING_INDEX = np.array([int(w) for w in DIVERGENCE_WARNINGS])
NON_FINITE_TARGETS = "non-finite PD targets (the reference or the policy produced NaN or infinity)"


class SteppedReference(Protocol):
    """What the core reads of a reference (``skillmotion_runner.reference.Reference``, or a command schedule's)."""

    name: str

    @property
    def duration_s(self) -> float: ...

    def at(self, t: float) -> RefState: ...


class ContactClassifier:
    """Which bodies touch the floor: feet (fine), knees and hips (briefly fine), anything else (a fall).

    Whether a knee, hip or other body on the floor is a fall depends on the reference: the
    classifier names the geoms touching it, ``FallDetector.condition`` compares them with the
    reference's (geoms, not bodies: a knee link's lowest part is a brace by the ankle, about 4 cm
    up whenever the foot is flat, while the knee itself is the shin capsule at the joint).
    """

    OTHER, LEFT, RIGHT, ALLOWED, BRIEF = 0, 1, 2, 3, 4

    def __init__(self, scene: Scene) -> None:
        m = scene.model
        body = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)  # noqa: E731
        kind = np.zeros(m.nbody, dtype=np.int64)
        for n in FOOT_CONTACT_BODIES:
            kind[body(n)] = self.ALLOWED
        for n in BRIEF_CONTACT_BODIES:
            kind[body(n)] = self.BRIEF
        kind[body(FOOT_BODIES[0])], kind[body(FOOT_BODIES[1])] = self.LEFT, self.RIGHT
        self.geom_kind = kind[m.geom_bodyid]  # per geom, so one lookup classifies a contact
        self.floor = scene.floor_geom
        self.touch = tuple(Touch(m.body(int(m.geom_bodyid[g])).name, m.geom(g).name) for g in range(m.ngeom))

    def classify(self, d: mujoco.MjData) -> tuple[np.ndarray, tuple[Touch, ...], tuple[Touch, ...]]:
        """Foot contacts (left, right: 0/1), and the other geoms on the floor: never allowed, briefly allowed."""
        feet = np.zeros(2)
        if not d.ncon:
            return feet, (), ()
        geoms = d.contact.geom[:d.ncon]
        on_floor = (geoms[:, 0] == self.floor) | (geoms[:, 1] == self.floor)
        if not on_floor.any():
            return feet, (), ()
        g = np.where(geoms[on_floor, 0] == self.floor, geoms[on_floor, 1], geoms[on_floor, 0])
        kinds = self.geom_kind[g]
        feet[0], feet[1] = float((kinds == self.LEFT).any()), float((kinds == self.RIGHT).any())
        return feet, self._touches(g[kinds == self.OTHER]), self._touches(g[kinds == self.BRIEF])

    def _touches(self, geoms: np.ndarray) -> tuple[Touch, ...]:
        return tuple(self.touch[i] for i in np.unique(geoms)) if geoms.size else ()


def proprio_of(scene: Scene, d: mujoco.MjData) -> Proprio:
    """What a tracker observes of the simulated robot: joint and root state, read from ``d``."""
    return Proprio(q=d.qpos[scene.joint_qpos].copy(), qd=d.qvel[scene.joint_dof].copy(), root_pos=d.qpos[0:3].copy(),
                   root_quat=d.qpos[3:7].copy(), root_lin_vel=d.qvel[0:3].copy(),
                   root_ang_vel_body=d.qvel[3:6].copy(),  # a free joint's angular velocity is in the body frame
                   torso_quat=d.xquat[scene.torso_body].copy())


def initial_state(scene: Scene, d: mujoco.MjData, reference: SteppedReference, rng: np.random.Generator,
                  noise: float) -> None:
    """The reference's first frame at rest, lowered so the lowest geometry clears the floor by 1 mm."""
    r = reference.at(0.0)
    d.qpos[:] = scene.model.qpos0
    d.qpos[0:3] = r.root_pos
    d.qpos[3:7] = r.root_quat
    d.qpos[scene.joint_qpos] = r.joint_pos + (rng.normal(0.0, noise, r.joint_pos.shape) if noise > 0 else 0.0)
    d.qvel[:] = 0.0
    mujoco.mj_kinematics(scene.model, d)
    low = float(CollisionGeometry(scene.model, exclude=(scene.floor_geom,)).lowest_z(d).min())
    d.qpos[2] += INITIAL_CLEARANCE_M - low
    mujoco.mj_forward(scene.model, d)


def divergence(d: mujoco.MjData) -> str | None:
    """Why the state after a physics step cannot be trusted, or None."""
    counts = d.warning.number[WARNING_INDEX]
    if counts.any():
        warned = [w.name.removeprefix("mjWARN_") for w, c in zip(DIVERGENCE_WARNINGS, counts) if c > 0]
        return f"physics diverged (MuJoCo reset the state: {', '.join(warned)})"
    # written so that NaN fails it too (comparisons with NaN are false)
    if not (np.abs(d.qvel).max() <= MAX_JOINT_SPEED and np.isfinite(d.qpos).all()):
        return "physics diverged (non-finite or runaway state)"
    return None


def step_physics(model: mujoco.MjModel, data: mujoco.MjData, decimation: int) -> None:
    """One control step's physics: ``decimation`` MuJoCo steps with the PD law in the actuators (the only
    place MuJoCo is stepped: an episode, a recovery controller and the calibration scripts all call it)."""
    mujoco.mj_step(model, data, nstep=decimation)


def episode_steps(reference: SteppedReference, control_dt: float, extra_time_s: float = 0.0) -> int:
    """Control steps that cover the reference (and ``extra_time_s`` of holding its last frame)."""
    return int(np.floor((reference.duration_s + extra_time_s) / control_dt + 1e-9))


class StepObserver(Protocol):
    """What an episode reports to (metrics and loggers, or a rollout's recorder)."""

    def step(self, ep: Episode, feet: np.ndarray) -> None:
        """After a control step that did not diverge (``ep.proprio``, ``ep.ref``, ``ep.data`` are current)."""

    def event(self, ev: Event) -> None: ...


class Episode:
    """One episode's physics, judgement and reporting, advanced by a driver one control step at a time.

    ``k`` counts completed control steps; ``t`` is the time at which the next one starts.
    """

    def __init__(self, reference: SteppedReference, spec: TrackerSpec, config: EpisodeConfig, *,
                 observer: StepObserver | None = None, n_steps: int | None = None, scene: Scene | None = None) -> None:
        self.reference, self.spec, self.config, self.observer = reference, spec, config, observer
        self.scene = scene or build_scene(spec.scene_config())
        self.perturb = Perturbation(config.perturb, config.seed, self.scene, spec.control_dt)  # perturbation hook
        self.scene = self.perturb.scene  # perturbation hook: the episode's own model when dynamics change
        self.model, self.data = self.scene.model, self.scene.new_data()
        self.dt = spec.control_dt
        self.rng = np.random.default_rng(config.seed)
        self._start_state()
        self.contacts = ContactClassifier(self.scene)
        self.falls = FallDetector(control_dt=self.dt)
        self.ref_low_z = getattr(reference, "lowest_z", None)
        self.n_steps = episode_steps(reference, self.dt, config.extra_time_s) if n_steps is None else n_steps
        self.proprio = proprio_of(self.scene, self.data)
        self.observation = self.perturb.observe(self.proprio)  # perturbation hook: what the tracker sees
        self.k = 0
        self.fall: tuple[float, str] | None = None
        self.fall_condition: str | None = None  # the last step's fall condition (``FallDetector.condition``)
        self.feet: np.ndarray = np.zeros(2)  # the last step's foot contacts (left, right)
        self.failure: str | None = None
        self.done = self.n_steps <= 0
        self.target: np.ndarray = np.zeros(len(spec.kp))
        self.action: np.ndarray = self.target
        self.ref: RefState = reference.at(0.0)

    def _start_state(self) -> None:
        cfg, d = self.config, self.data
        if cfg.initial_qpos is not None:
            d.qpos[:] = cfg.initial_qpos  # a given state, e.g. where a previous episode ended
            d.qvel[:] = cfg.initial_qvel if cfg.initial_qvel is not None else 0.0
            mujoco.mj_forward(self.model, d)
        else:
            initial_state(self.scene, d, self.reference, self.rng, cfg.joint_noise_rad)

    @property
    def t(self) -> float:
        """The time the next control step starts at."""
        return self.k * self.dt

    @property
    def needs_physics(self) -> bool:
        """Whether the driver must step MuJoCo now (after ``apply``; a kinematic replay sets its state there)."""
        return not self.done and not self.spec.kinematic

    def emit(self, ev: Event) -> None:
        if self.observer is not None:
            self.observer.event(ev)

    def _fail(self, t: float, reason: str) -> None:
        self.failure = reason
        self.done = True
        self.emit(Event(time=t, kind="physics_failure", text=reason))

    def apply(self, target: np.ndarray, action: np.ndarray) -> None:
        """Hand the control step's PD targets (and the policy's raw action, for the record) to the robot."""
        t = self.t
        for ev in self.perturb.before_physics(self.data, self.k):  # perturbation hook: start events, pushes
            self.emit(ev)
        target = self.perturb.target(target)  # perturbation hook: action delay
        self.target, self.action = target, action
        self.ref = ref = self.reference.at(t + self.dt)
        if not np.isfinite(target).all():
            self._fail(t, NON_FINITE_TARGETS)
            return
        d = self.data
        if self.spec.kinematic:
            d.qpos[0:3], d.qpos[3:7], d.qpos[self.scene.joint_qpos] = ref.root_pos, ref.root_quat, ref.joint_pos
            d.qvel[:] = 0.0
            d.qvel[self.scene.joint_dof] = ref.joint_vel
            mujoco.mj_forward(self.model, d)
        else:
            d.ctrl[:] = target

    def physics(self) -> None:
        """The control step's physics with the decimation of the spec in control (``step_physics``)."""
        step_physics(self.model, self.data, self.spec.decimation)

    def after_physics(self) -> None:
        """Check, read back and judge the state the physics produced; report it; end the episode if due."""
        if self.done:
            return
        t_end = self.t + self.dt
        reason = divergence(self.data)
        if reason is not None:
            self._fail(t_end, reason)
            return
        d, ref = self.data, self.ref
        self.proprio = proprio_of(self.scene, d)
        self.observation = self.perturb.observe(self.proprio)  # perturbation hook: what the tracker sees
        self.feet, bad, brief = self.contacts.classify(d)
        self.k += 1
        if self.observer is not None:
            self.observer.step(self, self.feet)
        low: Any = None if self.ref_low_z is None else partial(self.ref_low_z, ref.frame)
        self.fall_condition = self.falls.condition(float(self.proprio.root_pos[2]), float(ref.root_pos[2]), bad,
                                                   brief, ref_low_z=low)
        self.fall = self.falls.update(t_end, self.fall_condition)
        if self.fall is not None:
            self.emit(Event(time=self.fall[0], kind="fall", text=self.fall[1]))
            self.done = True
        elif self.k >= self.n_steps:
            self.done = True

