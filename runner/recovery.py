"""Executable recovery: when a fall is predicted, a standing controller takes over until the robot is stable.

The recovery controller is holosoma LOCO with a zero velocity command (its robust stance
and balance behaviour). LOCO was trained with other physics than the tracker it replaces
(TWIST2: 1 ms physics, decimation 20, its own PD gains; LOCO: 5 ms, decimation 4, the gains
of its ONNX metadata, its armature), so ``takeover`` switches the episode's model to LOCO's
spec and ``hand_back`` back to the spec that was in control, both with
``runner.routing.apply_spec``: the model must be the episode's private copy
(``runner.routing.private_scene``), never a shared compiled scene.

Stable means, for ``hold_s`` without a break: pelvis angular speed under ``max_ang_speed``,
pelvis linear speed under ``max_lin_speed``, both feet on the floor, pelvis tilt under
``max_tilt_rad`` and pelvis above ``min_pelvis_z``. Not stable within ``timeout_s``, or fallen
by the persistent-fall rule (``runner.falls``, against a standing pelvis height), is a failed
recovery. Once stable, the episode asks a ``Replanner`` for the rest of its plan, composed
from the measured state (the application layer implements it with the composer).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import mujoco
import numpy as np

from runner.fall_predict import tilt
from runner.falls import FallDetector
from runner.g1_constants import JOINT_NAMES
from runner.reference import Reference
from runner.routing import apply_spec
from runner.scene import Scene, build_scene
from runner.stepping import ContactClassifier, proprio_of
from runner.trackers.base import Tracker, TrackerSpec
from skillmotion_io.build import make_trajectory

RECOVERY_TRACKER = "holosoma-loco"
STANDING_PELVIS_Z = 0.75  # m: the pelvis height the fall rule judges a recovering robot against


@dataclass(frozen=True, kw_only=True)
class RecoveryConfig:
    """When a recovering robot counts as stable, and how long it may take (module docstring)."""

    max_ang_speed: float = 0.5  # rad/s, pelvis
    max_lin_speed: float = 0.2  # m/s, pelvis
    max_tilt_rad: float = 0.2
    min_pelvis_z: float = 0.6  # m
    hold_s: float = 0.5
    timeout_s: float = 5.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> RecoveryConfig:
        unknown = sorted(set(doc) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"recovery config: unknown field {unknown[0]!r}")
        return cls(**{k: float(v) for k, v in doc.items()})


DEFAULT_RECOVERY = RecoveryConfig()


@dataclass(frozen=True, eq=False)
class MeasuredState:
    """The robot's state where the remainder of a plan starts (runner joint order, world frame)."""

    joint_pos: np.ndarray  # (J,)
    joint_vel: np.ndarray  # (J,)
    root_pos: np.ndarray  # (3,)
    root_quat: np.ndarray  # (4,) w,x,y,z
    root_lin_vel: np.ndarray  # (3,) world
    root_ang_vel: np.ndarray  # (3,) world
    joint_names: tuple[str, ...] = JOINT_NAMES

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(map(float, v)) if isinstance(v, np.ndarray) else list(v)) for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> MeasuredState:
        arrays = {k: np.asarray(doc[k], dtype=np.float64) for k in
                  ("joint_pos", "joint_vel", "root_pos", "root_quat", "root_lin_vel", "root_ang_vel")}
        return cls(**arrays, joint_names=tuple(doc.get("joint_names", JOINT_NAMES)))


def measured_state(scene: Scene, data: mujoco.MjData) -> MeasuredState:
    """The state of ``data`` as the replanner takes it (what the tracker observes, angular velocity in the world)."""
    p = proprio_of(scene, data)
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, p.root_quat)
    return MeasuredState(joint_pos=p.q, joint_vel=p.qd, root_pos=p.root_pos, root_quat=p.root_quat,
                         root_lin_vel=p.root_lin_vel, root_ang_vel=rot.reshape(3, 3) @ p.root_ang_vel_body)


class Replanner(Protocol):
    """Composes the rest of a plan from a measured state (implemented by the application layer)."""

    def replan(self, remaining: Sequence[str], state: MeasuredState, *, name: str = "replanned") -> Reference:
        """A reference whose first frame is ``state``'s pose and whose skills are ``remaining``, in order."""
        ...


def current_skill(reference: Reference, t: float) -> int:
    """Index among ``reference``'s skill segments of the one running at ``t`` (in a transition: the next one;
    past the last: their count)."""
    frame = min(int(t * reference.fps + 1e-9), reference.num_frames - 1)
    skills = [s for s in reference.segments if s.kind == "skill"]
    for k, s in enumerate(skills):
        if frame < s.end_frame:
            return k
    return len(skills)


class PlanProgress:
    """Where an episode is in its plan across replans: the interrupted skill is retried once, then skipped."""

    def __init__(self, plan: Sequence[str]) -> None:
        self.plan = list(plan)
        self.offset = 0  # plan index of the current reference's first skill
        self.retried: set[int] = set()

    def remaining(self, reference: Reference, t: float) -> list[str]:
        """The plan left after an interruption at ``t`` of ``reference`` (the current one): from the
        interrupted skill when it has not been retried yet, else from the one after it."""
        i = self.offset + current_skill(reference, t)
        if i in self.retried:
            i += 1
        else:
            self.retried.add(i)
        self.offset = i
        return self.plan[i:]


def standing_reference(state: MeasuredState, name: str = "recovery stand") -> Reference:
    """Two identical frames of ``state``'s pose: a reference at rest, so LOCO's command is zero."""
    pose = lambda x: np.repeat(np.asarray(x, dtype=np.float64)[None], 2, axis=0)  # noqa: E731
    traj = make_trajectory(fps=30.0, joint_names=JOINT_NAMES, joint_pos=pose(state.joint_pos),
                           root_pos=pose(state.root_pos), root_quat_wxyz=pose(state.root_quat))
    return Reference(traj, name)


@dataclass(frozen=True)
class RecoveryStatus:
    """After a recovery step: ``running``, ``stable`` (held long enough) or ``failed`` (timeout or fall)."""

    state: str
    time: float  # episode time
    elapsed_s: float  # since the takeover
    stable_s: float  # how long the stability condition has held
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class RecoveryController:
    """LOCO standing on the episode's own model and data; ``takeover`` -> ``step`` until not running ->
    ``hand_back``."""

    def __init__(self, tracker: Tracker | None = None, config: RecoveryConfig = DEFAULT_RECOVERY) -> None:
        if tracker is None:
            from runner.trackers import make_tracker

            tracker = make_tracker(RECOVERY_TRACKER)
        self.tracker, self.config = tracker, config
        self.t0 = self.t = 0.0
        self.stable_s = 0.0

    def takeover(self, scene: Scene, data: mujoco.MjData, t: float, in_control: TrackerSpec) -> None:
        """Take the robot of ``data`` at episode time ``t`` from the tracker of spec ``in_control``.

        ``scene`` is the episode's private scene (``runner.routing.private_scene``): its model is
        switched to LOCO's physics until ``hand_back``."""
        if scene.model is build_scene(in_control.scene_config()).model:
            raise ValueError("recovery switches the model's physics: give the episode's private scene "
                             "(runner.routing.private_scene), not a shared one")
        self.scene, self.data, self.in_control = scene, data, in_control
        self.contacts = ContactClassifier(scene)
        apply_spec(scene.model, self.tracker.spec)
        data.qacc_warmstart[:] = 0.0  # another timestep: the last solution is no warm start there
        mujoco.mj_forward(scene.model, data)
        self.t0 = self.t = t
        self.stable_s = 0.0
        self.falls = FallDetector(control_dt=self.tracker.spec.control_dt)
        self.tracker.reset(standing_reference(measured_state(self.scene, self.data)),
                           proprio_of(self.scene, self.data))

    def step(self) -> RecoveryStatus:
        """One LOCO control step; the caller may set ``data.xfrc_applied`` before it (a push)."""
        spec, cfg, d = self.tracker.spec, self.config, self.data
        target, _ = self.tracker.act(self.t - self.t0, proprio_of(self.scene, d))
        d.ctrl[:] = target
        mujoco.mj_step(self.scene.model, d, nstep=spec.decimation)
        self.t += spec.control_dt
        feet, bad, brief = self.contacts.classify(d)
        elapsed = self.t - self.t0
        if not np.isfinite(d.qpos).all():
            return RecoveryStatus("failed", self.t, elapsed, 0.0, "physics diverged")
        fall = self.falls.update(self.t, self.falls.condition(float(d.qpos[2]), STANDING_PELVIS_Z, bad, brief))
        if fall is not None:
            return RecoveryStatus("failed", self.t, elapsed, 0.0, f"fell: {fall[1]}")
        calm = (float(np.linalg.norm(d.qvel[3:6])) < cfg.max_ang_speed
                and float(np.linalg.norm(d.qvel[0:3])) < cfg.max_lin_speed
                and bool(feet.all()) and tilt(d.qpos[3:7]) < cfg.max_tilt_rad and float(d.qpos[2]) > cfg.min_pelvis_z)
        self.stable_s = self.stable_s + spec.control_dt if calm else 0.0
        if self.stable_s >= cfg.hold_s - 1e-9:
            return RecoveryStatus("stable", self.t, elapsed, self.stable_s)
        if elapsed >= cfg.timeout_s - 1e-9:
            return RecoveryStatus("failed", self.t, elapsed, self.stable_s, f"not stable within {cfg.timeout_s} s")
        return RecoveryStatus("running", self.t, elapsed, self.stable_s)

    def run(self, max_steps: int | None = None) -> RecoveryStatus:
        """Step until stable or failed (the timeout bounds it)."""
        n = max_steps or int(np.ceil(self.config.timeout_s / self.tracker.spec.control_dt)) + 1
        status = self.step()
        for _ in range(n - 1):
            if status.state != "running":
                break
            status = self.step()
        return status

    def hand_back(self) -> MeasuredState:
        """The model back to the physics of the tracker that was in control; the robot's measured state."""
        apply_spec(self.scene.model, self.in_control)
        self.data.qacc_warmstart[:] = 0.0
        mujoco.mj_forward(self.scene.model, self.data)
        return measured_state(self.scene, self.data)
