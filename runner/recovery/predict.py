"""Will the robot fall? Early signs, before the persistent-fall rule of ``skillmotion_runner.falls`` fires,
and a look-ahead that may confirm them.

The fall rule waits for its condition (pelvis low, a body on the floor) to hold 0.5 s, and the
condition itself only arises once the robot is on its way down: too late to catch it. A
recovery controller needs warning while the feet can still be placed. The predictor watches
four signs, each judged against the reference so that a squat, a lean or a hop is no alarm:

* the pelvis below the reference's (counted at most ``ref_height_cap_m`` high: a jump the
  robot does not make is no fall) by ``height_drop_m``;
* the pelvis tilted (angle of its z axis from vertical) beyond the reference's by ``tilt_excess_rad``;
* the whole-body angular momentum about the centre of mass (MuJoCo ``subtree_angmom`` of the
  pelvis subtree) minus the reference's own, horizontal part, beyond ``angmom`` (kg m^2/s), with the
  robot's own at least ``own_angmom_min`` and its pelvis tilted at least ``angmom_tilt_excess_min``
  beyond the reference's: the robot rotating as a whole in a way the motion does not. A robot that
  stays more upright than a reference bending and swinging (a lift, a spin) differs from it in
  angular momentum a lot, yet is not falling: under the sim2real profile these two conditions
  removed every takeover of that kind (``python bench/studies/recovery_trial.py``; see ``skillmotion_runner.recovery.controllers.settle``);
* a milder tilt (``joint_tilt_rad``) and a milder rotation (``joint_angmom``) together;
* no foot on the floor for ``unsupported_s`` while the reference keeps one there.

A sign must hold ``persist_steps`` consecutive control steps (0.1 s at 50 Hz). The thresholds, the
confirmation rule and the look-ahead's settings are ``skillmotion_runner.recovery.config``'s. Calibration
(``python bench/studies/fall_prediction.py --series``, TWIST2): 60 pushed episodes (300-1000 N for 0.2 s on
the pelvis, four directions, on a TWIST2 walk, a GMT waltz and a GMT walk) of which 41 fell, and 34
plain runs of real clips (10 TWIST2 walks, 8 GMT clips, 16 ASAP clips) of which none fell. With these
thresholds every one of the 41 falls was predicted before the fall condition began, by 0.42 s
(median; least 0.12 s), i.e. 0.90 s before the persistent rule fires; 2 of the 34 plain runs were
warned (two ASAP jumps with turns the robot does not make); of the 19 pushes that did not end in
a fall, 3 were warned. On the 36 other ASAP clips (not used to choose the thresholds) 2 of the 35
that did not fall were warned (two forward jumps), and the one fall (a level-5 forward jump) was
warned at the step its fall condition began, 0.48 s before the rule fired.

Against plain composed runs (``python bench/studies/fall_calibration.py --tasks 24``: CHOREO compositions
TWIST2 completes unaided under the benchmark's pushes) these thresholds warned 1 of 7 completed
calibration runs and 1 of 17 held-out ones (the held-out half holds the ``--budget small`` tasks).
The rotation and tilt thresholds times 1.5 (the smallest factor warning no calibration run)
warned none of either half and still predicted all 27 falls of a push sweep (the 3 clips above,
300/600/1000 N, 4 directions), but later: a median 0.22 s (least 0.08 s) before the fall condition
instead of 0.34 s (0.12 s); the catch rate on that sweep was 1 of 27 either way, yet the 250 N shove
of the GMT walk that the defaults catch (tests/test_fall_recovery.py) was no longer caught. The
defaults stay; the factor is ``fall_calibration.scaled`` (bench/studies).

:class:`ConfirmRule` can ask more than a prediction before the robot is taken from its tracker:
that the reference-relative fall condition of ``skillmotion_runner.falls`` has begun (the persistent rule not yet
fired), or that the prediction has held ``hold_s``; ``first_takeover`` judges recorded values
(with the condition recorded as ``condition`` 0/1) under a rule, as ``first_warning`` does. On the
benchmark's pushes (``bench long-horizon --perturb push --seeds 2 --budget small``) the predictor alone
took over 4 times in 24 episodes, every one a false alarm, 2 of them ending episodes plain CHOREO
completes. Measured, three rules against the predictor alone: on plain runs (``python
bench/studies/fall_calibration.py --tasks 24 --holds 0.04,0.1,0.3``: 7 calibration and 17 held-out completed
runs, none fell) the predictor alone warned 1 of each half, the fall condition none, a hold of 0.04 s
one held-out run, 0.1 or 0.3 s none; on pushes (``python bench/studies/fall_prediction.py --clips`` the TWIST2
walk, GMT waltz and GMT walk ``--forces 250,400,700 --directions 0,90,180,270 --recover --summary
--confirm ...``, 36 episodes, 19 falls without recovery) the predictor alone took over in 21 and
caught 5, 0.94 s (median; least 0.68 s) before the persistent rule; confirmed by the fall condition
19 takeovers, 0.48 s before it; by a hold of 0.1 s (alone or with the condition) 19, 0.80 s; of
0.3 s 19, 0.60 s; every confirmed rule caught none (LOCO's window closes within two control steps of
the first warning; a GMT-walk sweep with holds of 0.04 and 0.2 s caught none either). All confirmed
rules warn no held-out run and catch the same, so the default is the one furthest from a false
alarm: the fall condition must agree, never time alone (a 0.1 s hold gives 0.32 s more lead but is
three control steps from the 0.04 s that warned a held-out run). The 250 N shove of the GMT walk is no longer caught.

Those figures are LOCO's, whose takeover costs the tracker's lead and whose false alarms end
episodes. Since recovery settles the tracker in control instead (``skillmotion_runner.recovery.controllers.settle``), a false alarm
costs a pause and a retry, while the lead decides the catch: on the 22 falls of the 130-task
sim2real run (``python bench/studies/recovery_trial.py --records bench/out/long_horizon_sim2real_x3/records.jsonl
--falls 22 --completed 0``) settling completed 5 plans taking over at once and 1 with
``--confirm '{"by_condition": true, "hold_s": 0.1}'``. So the supervisor's default (``skillmotion_runner.recovery.config.RecoveryPolicy``) takes over at
the first prediction (``PREDICTOR_ONLY``); ``ConfirmRule()`` remains for studies of
LOCO. The two conditions on the angular-momentum sign (``own_angmom_min``,
``angmom_tilt_excess_min``) were added after the calibration above and were not re-measured on
its push sweeps.

**The look-ahead** (:func:`look_ahead`). The predictor reads signs of one instant against the
reference. A deep squat the robot is late out of, or a lean it corrects a moment later, looks like the
start of a fall, and a takeover there can turn a run the tracker would have finished into a fall: the
settle reference pulls a robot out of a crouch toward a stand. The look-ahead
confirms a prediction by a rollout instead. From the robot's measured state, a clone of the tracker
in control (``Tracker.clone``: its history and last action too) follows the episode's own reference
for ``horizon_s`` on the *nominal* model of the tracker's spec. It never uses the episode's drawn
dynamics, action delay, noise or future pushes, which a real robot would not know either. The
takeover goes ahead only if the reference-relative fall condition of ``skillmotion_runner.falls`` arises in the
rollout within the horizon. While a prediction holds and the rollout says the robot stays up, the
look-ahead is run again every ``every_s``. A routed tracker's switches are not rolled out: the
tracker active at the prediction goes on alone.

A rollout is one short episode of the stepping core (``skillmotion_runner.stepping.Episode``) started from the
measured state, so it costs ``horizon_s`` of simulated time, and it runs only while a prediction holds.
On the nominal profile it reproduces the episode it was cloned from to the bit (tests/test_lookahead.py).

Measured, and off by default (``horizon_s`` 0), because under the sim2real profile it does not tell the
falls from the false alarms. With ``python bench/studies/recovery_trial.py --records
bench/out/long_horizon_sim2real_x3/records.jsonl --controllers tracker --lookahead '{"horizon_s": 1.0}'``,
and the 0.4 s settle then in force:

* on the 22 falls of plain CHOREO (``--falls 22 --completed 0``), none was saved, against 5 without the
  look-ahead. The early warnings that settling catches are the very ones whose nominal rollout stays up:
  the drawn robot is weaker than the model. The takeover came later, and was too late;
* on the 4 completed episodes that recovery lost in that arm's run (``--only`` with their ``TASK:SEED``), the
  rollout fell in 3 of them as well, so 3 were still lost.

A rollout that also applied the robot's one-step action delay saved 1 of the 5 saved falls and lost 2 of
the 4. It was tried on those 9 episodes only and is not kept. A single rollout near a fall is as
chaotic as the fall: settle times of 0.25 and 0.8 s instead of 0.4 changed which of the same 9 episodes
completed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, cast

import mujoco
import numpy as np

from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.execute import advance
from skillmotion_runner.falls import REF_FLOOR_TOLERANCE_M, Persistence
from skillmotion_runner.recovery.config import DEFAULT_PREDICTOR, ConfirmRule, PredictorConfig
from skillmotion_runner.recovery.state import Offset
from skillmotion_runner.reference import Reference, RefState
from skillmotion_runner.routing import ShiftedReference
from skillmotion_runner.scene import Scene, build_scene
from skillmotion_runner.stepping import Episode
from skillmotion_runner.trackers.base import Tracker, TrackerSpec

PELVIS_BODY = 1  # the floating base: its subtree is the whole robot
FOOT_GEOM_MARK = "_foot"  # the foot collision geoms: left_foot1_collision ... right_foot7_collision


@dataclass(frozen=True, eq=False)
class Measured:
    """The signs the predictor reads from the simulated robot after a control step."""

    pelvis_z: float
    pelvis_quat: np.ndarray  # w,x,y,z
    angmom: np.ndarray  # (3,) world-frame angular momentum about the centre of mass, kg m^2/s
    feet: np.ndarray  # (2,) left, right foot on the floor (0/1)


@dataclass(frozen=True)
class Prediction:
    """A predicted fall: when its sign began, which sign, and the values that step."""

    time: float
    cause: str
    values: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return {"time": self.time, "cause": self.cause, "values": dict(self.values)}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> Prediction:
        return cls(time=float(doc["time"]), cause=str(doc["cause"]),
                   values={str(k): float(v) for k, v in doc.get("values", {}).items()})


def measure(model: mujoco.MjModel, data: mujoco.MjData, feet: np.ndarray) -> Measured:
    """The signs of ``data`` (``feet``: the contact classifier's foot contacts)."""
    mujoco.mj_subtreeVel(model, data)
    return Measured(pelvis_z=float(data.qpos[2]), pelvis_quat=data.qpos[3:7].copy(),
                    angmom=data.subtree_angmom[PELVIS_BODY].copy(), feet=np.asarray(feet, dtype=np.float64))


def tilt(quat_wxyz: np.ndarray) -> float:
    """Angle (rad) between a body's z axis and the world's vertical."""
    _, x, y, _ = quat_wxyz
    return float(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0)))


def reference_feet_down(ref_low_z: Mapping[str, float]) -> int:
    """How many feet the reference has on the floor (a foot is down when one of its geoms is)."""
    down = {name.split("_", 1)[0] for name, z in ref_low_z.items()
            if FOOT_GEOM_MARK in name and z <= REF_FLOOR_TOLERANCE_M}
    return len(down)


class ReferenceMomentum:
    """The reference's own angular momentum about its centre of mass, from its joint and root velocities."""

    def __init__(self, scene: Scene) -> None:
        self.model, self.data, self.qpos_adr = scene.model, scene.new_data(), scene.joint_qpos
        self.dof_adr = scene.joint_dof

    def __call__(self, ref: RefState) -> np.ndarray:
        m, d = self.model, self.data
        d.qpos[0:3], d.qpos[3:7], d.qpos[self.qpos_adr] = ref.root_pos, ref.root_quat, ref.joint_pos
        d.qvel[0:3] = ref.root_lin_vel
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, ref.root_quat)
        d.qvel[3:6] = rot.reshape(3, 3).T @ ref.root_ang_vel  # a free joint's angular velocity is in the body frame
        d.qvel[self.dof_adr] = ref.joint_vel
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_subtreeVel(m, d)
        return d.subtree_angmom[PELVIS_BODY].copy()


def judge(values: Mapping[str, float], cfg: PredictorConfig) -> str | None:
    """The first sign present in one step's ``values`` (``FallPredictor.signs``) under ``cfg``, or None;
    a pure function, so recorded values can be judged again under other thresholds (calibration)."""
    drop, excess, spin = values["height_drop_m"], values["tilt_excess_rad"], values["angmom"]
    unsupported = values["unsupported_s"]
    if drop > cfg.height_drop_m:
        return f"pelvis {drop:.2f} m below the reference"
    if excess > cfg.tilt_excess_rad:
        return f"pelvis tilted {np.degrees(excess):.0f} deg beyond the reference"
    if spin > cfg.angmom and values.get("angmom_abs", float("inf")) >= cfg.own_angmom_min \
            and excess >= cfg.angmom_tilt_excess_min:
        return f"angular momentum {spin:.1f} kg m^2/s"
    if excess > cfg.joint_tilt_rad and spin > cfg.joint_angmom:
        return f"pelvis tilted {np.degrees(excess):.0f} deg beyond the reference while rotating at {spin:.1f} kg m^2/s"
    if unsupported > cfg.unsupported_s:
        return f"no foot on the floor for {unsupported:.2f} s"
    return None


def first_warning(series: Sequence[Mapping[str, float]], cfg: PredictorConfig) -> int | None:
    """The step index at which ``FallPredictor.update`` would first predict a fall on recorded ``values``."""
    run = 0
    for k, values in enumerate(series):
        run = run + 1 if judge(values, cfg) is not None else 0
        if run >= cfg.persist_steps:
            return k
    return None


def first_takeover(series: Sequence[Mapping[str, float]], cfg: PredictorConfig, rule: ConfirmRule,
                   control_dt: float) -> int | None:
    """The step index at which a supervisor under ``rule`` would take over on recorded ``values`` (each with
    ``condition``: 1 where the fall condition held that step)."""
    run = 0
    for k, values in enumerate(series):
        run = run + 1 if judge(values, cfg) is not None else 0
        if run >= cfg.persist_steps and rule.confirms((run - cfg.persist_steps) * control_dt,
                                                      bool(values.get("condition", 0.0))):
            return k
    return None


class Confirmation:
    """Stateful ``ConfirmRule``: one per episode, ``update`` once per control step with that step's prediction."""

    def __init__(self, rule: ConfirmRule, control_dt: float) -> None:
        self.rule, self.control_dt = rule, control_dt
        self.reset()

    def reset(self) -> None:
        self._issued = 0  # consecutive steps with a prediction

    def update(self, predicted: bool, condition: bool) -> bool:
        """Whether to take over now."""
        self._issued = self._issued + 1 if predicted else 0
        return predicted and self.rule.confirms((self._issued - 1) * self.control_dt, condition)


class FallPredictor:
    """Stateful: one per episode, ``update`` once per control step."""

    def __init__(self, scene: Scene, control_dt: float, config: PredictorConfig = DEFAULT_PREDICTOR) -> None:
        self.control_dt, self.config = control_dt, config
        self.reference_momentum = ReferenceMomentum(scene)
        self.reset()

    def reset(self) -> None:
        self._persist = Persistence(self.config.persist_steps)
        self._unsupported_s = 0.0
        self.last_values: dict[str, float] = {}

    def signs(self, measured: Measured, reference: RefState,
              ref_low_z: Callable[[], Mapping[str, float]] | None = None) -> tuple[str | None, dict[str, float]]:
        """The first sign present (None: none) and the values it was judged on."""
        cfg = self.config
        drop = min(float(reference.root_pos[2]), cfg.ref_height_cap_m) - measured.pelvis_z
        excess = tilt(measured.pelvis_quat) - tilt(reference.root_quat)
        dl = measured.angmom - self.reference_momentum(reference)
        spin = float(np.hypot(dl[0], dl[1]))
        own = float(np.hypot(measured.angmom[0], measured.angmom[1]))
        if measured.feet.any():
            self._unsupported_s = 0.0
        elif ref_low_z is None or reference_feet_down(ref_low_z()) > 0:
            self._unsupported_s += self.control_dt
        values = {"height_drop_m": drop, "tilt_excess_rad": excess, "angmom": spin, "angmom_abs": own,
                  "unsupported_s": self._unsupported_s}
        self.last_values = values
        return judge(values, cfg), values

    def update(self, t: float, measured: Measured, reference: RefState,
               ref_low_z: Callable[[], Mapping[str, float]] | None = None) -> Prediction | None:
        """The prediction once a sign has held ``persist_steps`` steps (every step after, too), else None.

        ``ref_low_z`` (as for ``FallDetector.condition``) tells whether the reference has a foot
        down; without it, a robot with no foot on the floor is always unsupported.
        """
        cause, values = self.signs(measured, reference, ref_low_z)
        onset = self._persist.update(t, cause)
        return None if onset is None else Prediction(time=onset[0], cause=onset[1], values=values)


@dataclass(frozen=True)
class Outlook:
    """A rollout's verdict: whether the fall condition arose, when (episode time) and why."""

    falls: bool
    time: float | None = None
    cause: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def look_ahead(spec: TrackerSpec, data: mujoco.MjData, tracker: Tracker, reference: Reference, t: float,
               horizon_s: float) -> Outlook:
    """Roll a clone of ``tracker`` forward from ``data``'s state at episode time ``t`` on ``reference`` (episode
    clock) for ``horizon_s`` (module docstring, the look-ahead): one episode of the stepping core on the
    nominal model of ``spec``, judged by its fall condition each step. ``tracker`` and ``data`` are left
    untouched."""
    config = EpisodeConfig(initial_qpos=tuple(map(float, data.qpos)), initial_qvel=tuple(map(float, data.qvel)))
    ep = Episode(cast(Reference, ShiftedReference(reference, t)), spec, config, scene=build_scene(spec.scene_config()),
                 n_steps=int(round(horizon_s / spec.control_dt)))
    ep.data.ctrl[:], ep.data.qacc_warmstart[:] = data.ctrl, data.qacc_warmstart
    driver = Offset(tracker.clone(), -t)
    while not ep.done:
        advance(ep, driver)
        if ep.fall_condition is not None:
            return Outlook(True, t + ep.t, ep.fall_condition)
    if ep.failure is not None:
        return Outlook(True, t + ep.t, ep.failure)
    return Outlook(False)
