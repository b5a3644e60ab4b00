"""Recovery by the tracker in control: on a predicted fall it follows a settle reference to a stand.

A fall predicted under a general whole-body tracker (TWIST2) is mostly the tracker failing to follow a
motion the perturbed robot cannot make there and then, not the tracker failing to balance. Handing
the robot to another policy costs the warning's lead: holosoma LOCO (``loco``) runs other
physics and a walking gait that needs a swing phase to start (below: 1 of 22 sim2real falls caught).
The tracker in control keeps the robot instead, reset (as at a routed hand-over) on
a *settle reference*: from the measured pose at the takeover, the joints blend over ``settle_s``
(the quintic smoothstep, zero speed at both ends) to the tracker's default standing pose, the pelvis
to the height at which that pose stands on the floor (``standing_height``, from the episode's own
model), upright at the measured heading, every velocity zero. The robot is then judged stable or not
exactly as under LOCO (``RecoveryController.judge``), never before the blend has ended.

Measured (``python bench/studies/recovery_trial.py --records bench/out/long_horizon_sim2real_x3/records.jsonl
--falls 22 --completed 0 --controllers tracker,loco,auto``: the 22 episodes of 390 in which plain CHOREO
fell under the sim2real profile, every prediction taking over): settling completed 5 of the 22 plans
(7 of 23 takeovers caught), LOCO 1 (1 of 22), the automatic choice 4 (5 of 23). A catch needs lead: the
5 saved were taken over 0.54-1.74 s before the plain run's fall time (the onset of its fall
condition), most of the failed ones 0.1-0.6 s before. Blending to a crouch (knees 0.4 rad further) or carrying the measured root velocity
into the reference for 0.6 s each completed 4. On the first 120 episodes plain CHOREO completed, 7 had
a takeover and 2 of them were then lost (``--falls 0 --completed 120``). Those figures are for a blend of
0.4 s. A blend of 0.8 s (``--recovery '{"settle_s": 0.8}'``, now the default) lost 1 of the 120 and
still completed 5 of the 22 falls: pulled out of a deep crouch or lean more gently, a robot that was
never falling stays up. In the whole arm it completed 370 of 390 episodes against 369 with 0.4 s
(CHOREO alone: 368). Which episodes are saved and lost changes with either blend, so the difference
is within the noise of these runs. A predictor earlier by lower
tilt thresholds (``--predictor '{"tilt_excess_rad": 0.3, "joint_tilt_rad": 0.12, "joint_angmom": 4.0}'``)
completed 7 of the 22 but took over in 21 of the 120 and lost 4 of them: more lost than saved at the
benchmark's fall rate, so the calibrated thresholds stay. With the 0.8 s blend the same holds: the tilt
and rotation thresholds times 0.8 (``--predictor '{"tilt_excess_rad": 0.36, "angmom": 6.4,
"joint_tilt_rad": 0.16, "joint_angmom": 4.0}'``) completed 7 of the 22 and lost 4 of the 120 (21 with
a takeover), against 5 and 1 with the defaults.

What limits this controller is the warning, not the catch. Taking over a fixed time before the plain
run's fall time instead of at the prediction (``--lead 0.5,1,1.5,2,3``, falls only) completed 5, 9, 18,
18 and 14 of the 22 plans: warned 1.5 s ahead, settling and the retry save most falls, 5 of the 7 in
``bolt`` among them (the same asset retried from a stand). No sign recorded from the robot warns that
early at a tolerable false-alarm rate (``bench/studies/fall_signs.py``: at most 4 of the 22 falls for 7 of 120
completed runs warned, by thresholds chosen on those very runs).
"""

from __future__ import annotations

import mujoco
import numpy as np

from skillmotion_io import rotations
from skillmotion_runner.recovery.config import DEFAULT_RECOVERY, RecoveryConfig
from skillmotion_runner.recovery.controllers.loco import RecoveryController
from skillmotion_runner.recovery.predict import FOOT_GEOM_MARK
from skillmotion_runner.recovery.state import MeasuredState, RecoveryStatus, measured_state
from skillmotion_runner.reference import RefState
from skillmotion_runner.scene import Scene
from skillmotion_runner.stepping import proprio_of
from skillmotion_runner.trackers.base import Tracker, TrackerSpec


def smoothstep5(s: float) -> float:
    """The quintic 10s^3 - 15s^4 + 6s^5 on [0, 1]: zero speed and acceleration at both ends."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def standing_height(scene: Scene, joint_pos: np.ndarray) -> float:
    """The pelvis height (m) at which the robot, upright in ``joint_pos``, touches the floor with its
    lowest foot geom (signed distances from MuJoCo's ``mj_geomDistance``)."""
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    d.qpos[2], d.qpos[3:7] = 1.0, (1.0, 0.0, 0.0, 0.0)
    d.qpos[scene.joint_qpos] = joint_pos
    mujoco.mj_kinematics(m, d)
    floor = [i for i in range(m.ngeom) if m.geom_type[i] == mujoco.mjtGeom.mjGEOM_PLANE]
    feet = [i for i in range(m.ngeom) if FOOT_GEOM_MARK in (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) or "")]
    if not floor or not feet:
        raise ValueError("standing height: the scene has no floor plane or no foot geoms (names with '_foot')")
    fromto = np.zeros(6)
    gap = min(mujoco.mj_geomDistance(m, d, f, floor[0], 10.0, fromto) for f in feet)
    return 1.0 - float(gap)


class SettleReference:
    """What the tracker follows while it settles (module docstring); ``at`` is on the recovery's clock."""

    def __init__(self, state: MeasuredState, pose: np.ndarray, pelvis_z: float, settle_s: float) -> None:
        self.q0, self.q1 = np.asarray(state.joint_pos, dtype=float), np.asarray(pose, dtype=float)
        self.z0, self.z1 = float(state.root_pos[2]), float(pelvis_z)
        self.xy = np.asarray(state.root_pos[:2], dtype=float).copy()
        self.quat = rotations.yaw_quat(float(rotations.yaw(np.asarray(state.root_quat, dtype=float))))
        self.settle_s = settle_s
        self.name, self.fps, self.num_frames, self.segments = "settle", 50.0, 1, ()
        self.duration_s = float("inf")

    def at(self, t: float) -> RefState:
        s = smoothstep5(t / self.settle_s) if self.settle_s > 0 else 1.0
        return RefState(joint_pos=self.q0 + s * (self.q1 - self.q0), joint_vel=np.zeros_like(self.q0),
                        root_pos=np.array([*self.xy, self.z0 + s * (self.z1 - self.z0)]), root_quat=self.quat,
                        root_lin_vel=np.zeros(3), root_ang_vel=np.zeros(3), frame=0)

    def lowest_z(self, frame: int) -> dict[str, float]:
        return {}


class SettleController(RecoveryController):
    """``RecoveryController``'s interface and stability rule, with the tracker in control settling."""

    kind = "tracker"

    def __init__(self, config: RecoveryConfig = DEFAULT_RECOVERY) -> None:
        self.config = config
        self.t0 = self.t = 0.0
        self.stable_s = 0.0

    def takeover(self, scene: Scene, data: mujoco.MjData, t: float, in_control: TrackerSpec,
                 motor_factor: np.ndarray | None = None, tracker: Tracker | None = None,
                 ref_state: RefState | None = None) -> None:
        """``tracker`` (in control, of spec ``in_control``) settles from ``data``'s state at episode time ``t``;
        the physics stays the episode's (no spec switch, so ``motor_factor`` is already in the model)."""
        if tracker is None:
            raise ValueError("settling recovery needs the tracker in control")
        self.tracker, self.in_control = tracker, in_control
        self.begin(scene, data, t)
        pose = np.asarray(in_control.default_pose, dtype=float)
        self.reference = SettleReference(measured_state(scene, data), pose, standing_height(scene, pose),
                                         self.config.settle_s)
        tracker.reset(self.reference, proprio_of(scene, data))  # type: ignore[arg-type]

    def command_now(self) -> None:
        """Nothing to command: the settle reference is fixed at the takeover."""

    def step(self) -> RecoveryStatus:
        self.control()
        return self.judge(min_elapsed_s=self.config.settle_s)

    def following(self) -> RefState | None:
        return self.reference.at(self.t - self.t0)

    def describe(self, from_tracker: str) -> str:
        return f"{self.tracker.spec.name} settles to a stand"

    def hand_back(self) -> MeasuredState:
        """Nothing to switch back: the robot's measured state."""
        return measured_state(self.scene, self.data)
