"""Executable recovery by holosoma LOCO: when a fall is predicted, LOCO takes over until the robot is stable.

This is the ``"loco"`` controller of ``RecoveryConfig.controller`` (``skillmotion_runner.recovery.config``,
which holds the settings named here); the default, ``"tracker"``, keeps the tracker in control and settles
it to a stand (``skillmotion_runner.recovery.controllers.settle``, which measured more catches). The
stability rule here (``RecoveryController.judge``) serves both. LOCO is a velocity-command walking
policy. Strategies (``RecoveryConfig.strategy``):

* ``stand``: a zero command. LOCO then takes its standing branch (the gait phase held), so it
  balances in place but never steps: it catches little more than it would have survived anyway.
* ``step`` (in the spirit of capture-point control): every control step LOCO is commanded a
  walk along the measured horizontal velocity of the centre of mass (MuJoCo ``subtree_linvel``
  of the pelvis subtree, or the pelvis's own), in the robot's heading frame, times
  ``velocity_gain`` and clipped to ``max_speed``, plus a yaw rate ``yaw_gain`` times the
  measured one (clipped to ``max_yaw_rate``): the feet are placed where the body is going, and
  the command decays to zero as the robot slows. A command under ``min_command`` (above
  ``LOCO_STAND_EPS``, under which LOCO stands) is zero, so a non-zero command always walks.
  ``stand_s`` of zero command may come first. ``warm_start`` fills LOCO's one step of history
  (its last action, which reset zeroes) from the PD target in force at the takeover;
  ``phase_start`` and ``phase_advance_rad`` choose the gait phase a walk starts from (LOCO's
  own start lifts the right foot first, about 0.28 s in).

Measured (``python bench/studies/fall_prediction.py --recover --summary``, TWIST2 pushed on the pelvis
for 0.2 s, the TWIST2 walk, the GMT waltz and the GMT walk): at 300-1000 N in 8 directions
``stand`` caught 2 of 91 predicted falls, ``step`` 4 and ``step`` with the warm start (the
default) 5; at 200-300 N all three caught 4 of 14. The catches at 300 N and more are isolated
(on the GMT walk pushed with 400 N from 90 deg, caught, none of the 14 pushes 20-40 N or 10 deg
away was): at the first warning the pelvis moved faster than LOCO's 1 m/s command range in 43
of 44 predicted falls (median 3.2 m/s), in 17 with no foot on the floor. Pushes like the
benchmark's (60-300 N for 0.1 s) were never predicted to fall. On the 4-direction sweep at
300-1000 N (3 of 44 caught by ``step`` without the warm start) a 0.1 s standing phase first and
a velocity gain of 1.5 each caught 1; the lead foot, the phase advance, a gain of 0.5 and no yaw
term changed the count by at most one. LOCO was trained with other physics than the tracker it replaces
(TWIST2: 1 ms physics, decimation 20, its own PD gains; LOCO: 5 ms, decimation 4, the gains
of its ONNX metadata, its armature), so ``takeover`` switches the episode's model to LOCO's
spec and ``hand_back`` back to the spec that was in control, both with
``skillmotion_runner.routing.apply_spec``: the model must be the episode's private copy
(``skillmotion_runner.routing.private_scene``), never a shared compiled scene.

Stable means, for ``hold_s`` without a break: pelvis angular speed under ``max_ang_speed``,
pelvis linear speed under ``max_lin_speed``, both feet on the floor, pelvis tilt under
``max_tilt_rad`` and pelvis above ``min_pelvis_z``. Not stable within ``timeout_s``, or fallen
by the persistent-fall rule (``skillmotion_runner.falls``, against a standing pelvis height), is a failed
recovery. Once stable, the episode asks a ``Replanner`` for the rest of its plan, composed
from the measured state (``skillmotion_runner.recovery.state``; the application layer implements it
with the composer).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from skillmotion_io import rotations
from skillmotion_io.motion.build import make_trajectory
from skillmotion_runner.falls import FallDetector
from skillmotion_runner.g1_constants import JOINT_NAMES
from skillmotion_runner.recovery.config import DEFAULT_RECOVERY, RECOVERY_TRACKER, RecoveryConfig
from skillmotion_runner.recovery.predict import PELVIS_BODY, tilt
from skillmotion_runner.recovery.state import MeasuredState, RecoveryStatus, measured_state
from skillmotion_runner.reference import Reference, RefState
from skillmotion_runner.routing import apply_spec
from skillmotion_runner.scene import Scene, build_scene
from skillmotion_runner.stepping import ContactClassifier, proprio_of, step_physics
from skillmotion_runner.trackers.base import Proprio, Tracker, TrackerSpec
from skillmotion_runner.trackers.holosoma import LOCO_START_PHASE, HolosomaLocoTracker

STANDING_PELVIS_Z = 0.75  # m: the pelvis height the fall rule judges a recovering robot against


def standing_reference(state: MeasuredState, name: str = "recovery stand") -> Reference:
    """Two identical frames of ``state``'s pose: a reference at rest, so LOCO's command is zero."""
    pose = lambda x: np.repeat(np.asarray(x, dtype=np.float64)[None], 2, axis=0)  # noqa: E731
    traj = make_trajectory(fps=30.0, joint_names=JOINT_NAMES, joint_pos=pose(state.joint_pos),
                           root_pos=pose(state.root_pos), root_quat_wxyz=pose(state.root_quat))
    return Reference(traj, name)


class CommandReference:
    """What LOCO's reference adapter reads during a recovery: the measured pose at the robot's current
    heading, its root moving at the commanded velocity (``set``); everything else is ``base``'s."""

    def __init__(self, base: Reference) -> None:
        self.base = base
        r = base.at(0.0)
        self._pose = (r.joint_pos, np.zeros_like(r.joint_pos), r.root_pos)
        self.set(r.root_quat, np.zeros(3))

    def set(self, root_quat: np.ndarray, command: np.ndarray) -> None:
        """Command (vx, vy in the heading frame of ``root_quat``, yaw rate) from now on."""
        heading = rotations.yaw_quat(float(rotations.yaw(root_quat)))
        v = rotations.quat_rotate(heading, np.array([command[0], command[1], 0.0]))
        q, qd, p = self._pose
        self._state = RefState(joint_pos=q, joint_vel=qd, root_pos=p, root_quat=np.array(root_quat, dtype=float),
                               root_lin_vel=v, root_ang_vel=np.array([0.0, 0.0, command[2]]), frame=0)

    def at(self, t: float) -> RefState:
        return self._state

    def __getattr__(self, name: str) -> Any:
        return getattr(self.base, name)


class StepCommand:
    """The recovery command of a config's strategy, one control step at a time (module docstring).

    The measured velocity and yaw rate are low-pass filtered (time constant ``filter_s``) so the
    gait's own sway does not steer it, and the command fades by ``exp(-t / decay_s)`` once stepping
    has begun: walking in place sways the centre of mass, which would otherwise keep it walking."""

    def __init__(self, config: RecoveryConfig, model: mujoco.MjModel, data: mujoco.MjData, control_dt: float) -> None:
        self.config, self.model, self.data = config, model, data
        self.alpha = 1.0 if config.filter_s <= 0 else 1.0 - float(np.exp(-control_dt / config.filter_s))
        self.filtered = self.measure()

    def measure(self) -> np.ndarray:
        """Horizontal velocity (heading frame) and yaw rate (world) of the body the config names."""
        m, d = self.model, self.data
        if self.config.velocity_source == "com":
            mujoco.mj_subtreeVel(m, d)
            v = d.subtree_linvel[PELVIS_BODY].copy()
        else:
            v = d.qvel[0:3].copy()
        quat = d.qpos[3:7]
        v_h = rotations.quat_rotate_inverse(rotations.yaw_quat(float(rotations.yaw(quat))), np.array([v[0], v[1], 0.0]))
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, quat)
        return np.array([v_h[0], v_h[1], (rot.reshape(3, 3) @ d.qvel[3:6])[2]])

    def __call__(self, elapsed_s: float) -> np.ndarray:
        """The command (vx, vy in the heading frame, yaw rate) for the robot's state now."""
        cfg = self.config
        self.filtered += self.alpha * (self.measure() - self.filtered)
        stepping_s = elapsed_s - cfg.stand_s
        if cfg.strategy == "stand" or stepping_s < -1e-9:
            return np.zeros(3)
        fade = 1.0 if cfg.decay_s <= 0 else float(np.exp(-stepping_s / cfg.decay_s))
        lin = cfg.velocity_gain * fade * self.filtered[:2]
        speed = float(np.linalg.norm(lin))
        if speed > cfg.max_speed:
            lin *= cfg.max_speed / speed
        yaw_rate = float(np.clip(cfg.yaw_gain * fade * self.filtered[2], -cfg.max_yaw_rate, cfg.max_yaw_rate))
        cmd = np.array([lin[0], lin[1], yaw_rate])
        return cmd if np.abs(cmd).max() >= cfg.min_command else np.zeros(3)


def warm_start(tracker: Tracker, how: str, target: np.ndarray, proprio: Proprio) -> None:
    """LOCO's last action (its one step of history) as if it had commanded ``target`` ("target") or the
    present joint positions ("pose"); "none" leaves reset's zeros. A tracker without
    ``HolosomaLocoTracker.warm_start`` is left as reset left it."""
    if how == "none" or not isinstance(tracker, HolosomaLocoTracker):
        return
    tracker.warm_start(last_target=target if how == "target" else proprio.q)


def start_gait(tracker: Tracker, config: RecoveryConfig, command: np.ndarray) -> None:
    """Before the step a walk starts (LOCO standing, ``command`` non-zero): its gait phase (left, right;
    LOCO's own start (0, pi) swings the right foot first) from ``phase_start`` and ``phase_advance_rad``."""
    if not isinstance(tracker, HolosomaLocoTracker) or tracker.walking or not np.abs(command).any():
        return
    left_first = config.phase_start == "lead" and command[1] > 0
    start = np.array([np.pi, 0.0]) if left_first else np.array(LOCO_START_PHASE)
    tracker.warm_start(phase=start + config.phase_advance_rad)


class RecoveryController:
    """LOCO on the episode's own model and data, commanded by the config's strategy; ``takeover`` ->
    ``step`` until not running -> ``hand_back``. The default recovery is ``settle.SettleController``."""

    kind = "loco"  # RecoveryConfig.controller

    def __init__(self, tracker: Tracker | None = None, config: RecoveryConfig = DEFAULT_RECOVERY) -> None:
        if tracker is None:
            from skillmotion_runner.trackers import make_tracker

            tracker = make_tracker(RECOVERY_TRACKER)
        self.tracker, self.config = tracker, config
        self.t0 = self.t = 0.0
        self.stable_s = 0.0

    def takeover(self, scene: Scene, data: mujoco.MjData, t: float, in_control: TrackerSpec,
                 motor_factor: np.ndarray | None = None, tracker: Tracker | None = None,
                 ref_state: RefState | None = None) -> None:
        """Take the robot of ``data`` at episode time ``t`` from the tracker of spec ``in_control``.

        ``scene`` is the episode's private scene (``skillmotion_runner.routing.private_scene``): its model is
        switched to LOCO's physics until ``hand_back``, both times the episode's drawn motor strength
        ``motor_factor`` (``skillmotion_runner.perturb.Perturbation.motor_factor``). ``tracker``, the tracker in
        control, is not used: LOCO replaces it."""
        if scene.model is build_scene(in_control.scene_config()).model:
            raise ValueError("recovery switches the model's physics: give the episode's private scene "
                             "(skillmotion_runner.routing.private_scene), not a shared one")
        self.in_control, self.motor_factor = in_control, motor_factor
        apply_spec(scene.model, self.tracker.spec, motor_factor)
        data.qacc_warmstart[:] = 0.0  # another timestep: the last solution is no warm start there
        mujoco.mj_forward(scene.model, data)
        self.begin(scene, data, t)
        proprio = proprio_of(self.scene, self.data)
        self.command = CommandReference(standing_reference(measured_state(self.scene, self.data)))
        self.tracker.reset(self.command, proprio)  # type: ignore[arg-type]
        warm_start(self.tracker, self.config.warm_start, data.ctrl.copy(), proprio)
        self.strategy = StepCommand(self.config, scene.model, data, self.tracker.spec.control_dt)
        self.last_command = np.zeros(3)

    def step(self) -> RecoveryStatus:
        """One control step; the caller may set ``data.xfrc_applied`` before it (a push)."""
        self.control()
        return self.judge()

    def begin(self, scene: Scene, data: mujoco.MjData, t: float) -> None:
        """What every takeover starts afresh: the robot, the clock, the stability hold and the fall rule (on
        the control rate of ``self.tracker``, the tracker now in control)."""
        self.scene, self.data = scene, data
        self.contacts = ContactClassifier(scene)
        self.t0 = self.t = t
        self.stable_s = 0.0
        self.falls = FallDetector(control_dt=self.tracker.spec.control_dt)

    def command_now(self) -> None:
        """LOCO's command for the robot's state now (the strategy's), before it acts."""
        cfg, d = self.config, self.data
        self.last_command = self.strategy(self.t - self.t0)
        self.command.set(d.qpos[3:7], self.last_command)
        if cfg.phase_start != "fixed" or cfg.phase_advance_rad:
            start_gait(self.tracker, cfg, self.last_command)

    def control(self) -> None:
        """The command for now, the tracker's action, and the physics of one control step."""
        self.command_now()
        spec, d = self.tracker.spec, self.data
        target, _ = self.tracker.act(self.t - self.t0, proprio_of(self.scene, d))
        d.ctrl[:] = target
        step_physics(self.scene.model, d, spec.decimation)
        self.t += spec.control_dt

    def judge(self, min_elapsed_s: float = 0.0) -> RecoveryStatus:
        """Stable, failed or running after a control step (module docstring); never stable before
        ``min_elapsed_s`` since the takeover."""
        spec, cfg, d = self.tracker.spec, self.config, self.data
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
        if self.stable_s >= cfg.hold_s - 1e-9 and elapsed >= min_elapsed_s - 1e-9:
            return RecoveryStatus("stable", self.t, elapsed, self.stable_s)
        if elapsed >= cfg.timeout_s - 1e-9:
            return RecoveryStatus("failed", self.t, elapsed, self.stable_s, f"not stable within {cfg.timeout_s} s")
        return RecoveryStatus("running", self.t, elapsed, self.stable_s)

    def takeover_facts(self) -> dict[str, Any]:
        """What the record keeps of the last takeover beside its status (none here)."""
        return {}

    def following(self) -> RefState | None:
        """The reference state the controller follows now, for the logs (LOCO follows a command: None)."""
        return None

    def describe(self, from_tracker: str) -> str:
        """The takeover, in words, for its event."""
        return f"{self.tracker.spec.name} takes over from {from_tracker}"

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
        apply_spec(self.scene.model, self.in_control, self.motor_factor)
        self.data.qacc_warmstart[:] = 0.0
        mujoco.mj_forward(self.scene.model, self.data)
        return measured_state(self.scene, self.data)
