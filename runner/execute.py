"""Execute a reference with a tracker in MuJoCo: one episode, measured and logged.

The loop is: the tracker turns proprioception and the reference into PD targets;
MuJoCo's actuators apply the PD law for ``decimation`` physics steps; the state is
read back, checked for divergence and falls, and handed to the loggers. NaN or
diverging physics ends the episode as a failure with its reason, never an exception.
Falls are judged against the reference (``runner.falls``): a contact or a low pelvis
the reference itself has is none, so a kinematic replay is checked too and never falls.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial

import mujoco
import numpy as np

from runner.falls import FallDetector, Touch
from runner.g1_constants import BRIEF_CONTACT_BODIES, FOOT_BODIES, FOOT_CONTACT_BODIES, JOINT_NAMES
from runner.logs.base import EpisodeLogger
from runner.records import ENTRY_STEPS, EpisodeHeader, EpisodeRecord, Event, SegmentOutcome, StepRecord
from runner.reference import Reference
from runner.scene import Scene, build_scene
from runner.trackers.base import Proprio, Tracker
from skillmotion_io.kinematics import CollisionGeometry

INITIAL_CLEARANCE_M = 0.001  # the lowest collision geometry starts this far above the floor
MAX_JOINT_SPEED = 100.0  # rad/s (m/s for the root): beyond this the simulation has diverged
# MuJoCo resets the state by itself when it meets a bad qacc, qpos, qvel or ctrl, and only counts a
# warning: without looking at these counters a diverged episode would carry on from qpos0.
DIVERGENCE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                       mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADCTRL)
WARNING_INDEX = np.array([int(w) for w in DIVERGENCE_WARNINGS])
SEAM_KINDS = ("seam", "bridge", "exit")


@dataclass(frozen=True, kw_only=True)
class EpisodeConfig:
    seed: int = 0
    joint_noise_rad: float = 0.0  # std of Gaussian noise on the initial joint positions
    extra_time_s: float = 0.0  # keep running (holding the last frame) after the reference ends
    initial_qpos: tuple[float, ...] | None = None  # start here (MuJoCo qpos) instead of the first frame
    initial_qvel: tuple[float, ...] | None = None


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


def initial_state(scene: Scene, d: mujoco.MjData, reference: Reference, rng: np.random.Generator,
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


def run_episode(reference: Reference, tracker: Tracker, config: EpisodeConfig = EpisodeConfig(),
                loggers: tuple[EpisodeLogger, ...] = ()) -> EpisodeRecord:
    spec = tracker.spec
    scene = build_scene(spec.scene_config())
    m, d = scene.model, scene.new_data()
    rng = np.random.default_rng(config.seed)
    dt = spec.control_dt
    if config.initial_qpos is not None:
        d.qpos[:] = config.initial_qpos  # a given state, e.g. where a previous episode ended
        d.qvel[:] = config.initial_qvel if config.initial_qvel is not None else 0.0
        mujoco.mj_forward(m, d)
    else:
        initial_state(scene, d, reference, rng, config.joint_noise_rad)
    header = EpisodeHeader(asset=reference.name, tracker=spec.name, seed=config.seed, control_dt=dt,
                           physics_dt=spec.physics_dt, joint_names=JOINT_NAMES, body_names=scene.body_names,
                           segments=reference.segments, reference_fps=reference.fps,
                           reference_frames=reference.num_frames)
    for log in loggers:
        log.open(header)
    contacts = ContactClassifier(scene)
    falls = FallDetector(control_dt=dt)
    n_steps = int(np.floor((reference.duration_s + config.extra_time_s) / dt + 1e-9))
    proprio = proprio_of(scene, d)
    tracker.reset(reference, proprio)
    errors = np.zeros(n_steps)
    torque_abs_sum = torque_abs_max = saturated = 0.0
    seg_err = np.zeros(len(reference.segments))
    seg_n = np.zeros(len(reference.segments))
    seg_dq = [-1.0] * len(reference.segments)  # -1: no step in that segment yet
    seg_entry_dq = [-1.0] * len(reference.segments)
    is_seam = [s.kind in SEAM_KINDS for s in reference.segments]
    saturation_level = np.array(spec.effort_limit) * 0.999
    seam_dq = None
    events: list[Event] = []
    fall: tuple[float, str] | None = None
    failure: str | None = None
    last_segment = -1
    prev_q = proprio.q
    wall = time.perf_counter()
    steps_done = 0

    def emit(ev: Event) -> None:
        events.append(ev)
        for log in loggers:
            log.event(ev)

    for k in range(n_steps):
        t = k * dt
        target, action = tracker.act(t, proprio)
        ref = reference.at(t + dt)
        if not np.isfinite(target).all():
            failure = "non-finite PD targets (the reference or the policy produced NaN or infinity)"
            emit(Event(time=t, kind="physics_failure", text=failure))
            break
        if spec.kinematic:
            d.qpos[0:3], d.qpos[3:7], d.qpos[scene.joint_qpos] = ref.root_pos, ref.root_quat, ref.joint_pos
            d.qvel[:] = 0.0
            d.qvel[scene.joint_dof] = ref.joint_vel
            mujoco.mj_forward(m, d)
        else:
            d.ctrl[:] = target
            mujoco.mj_step(m, d, nstep=spec.decimation)
        counts = d.warning.number[WARNING_INDEX]
        if counts.any():
            warned = [w.name.removeprefix("mjWARN_") for w, c in zip(DIVERGENCE_WARNINGS, counts) if c > 0]
            failure = f"physics diverged (MuJoCo reset the state: {', '.join(warned)})"
            emit(Event(time=t + dt, kind="physics_failure", text=failure))
            break
        # written so that NaN fails it too (comparisons with NaN are false)
        if not (np.abs(d.qvel).max() <= MAX_JOINT_SPEED and np.isfinite(d.qpos[:7]).all()):
            failure = "physics diverged (non-finite or runaway state)"
            emit(Event(time=t + dt, kind="physics_failure", text=failure))
            break
        proprio = proprio_of(scene, d)
        feet, bad, brief = contacts.classify(d)
        torque = d.actuator_force.copy()
        err = float(np.abs(proprio.q - ref.joint_pos).mean())
        errors[k] = err
        steps_done = k + 1
        abs_torque = np.abs(torque)
        torque_abs_sum += float(abs_torque.mean())
        torque_abs_max = max(torque_abs_max, float(abs_torque.max()))
        saturated += float((abs_torque >= saturation_level).mean())
        seg = int(reference.segment_of_frame[min(ref.frame, reference.num_frames - 1)])
        seg_err[seg] += err
        seg_n[seg] += 1
        jump_now = float(np.abs(proprio.q - prev_q).max())
        seg_dq[seg] = max(seg_dq[seg], jump_now)
        if seg_n[seg] <= ENTRY_STEPS:
            seg_entry_dq[seg] = max(seg_entry_dq[seg], jump_now)
        if seg != last_segment:
            s = reference.segments[seg]
            emit(Event(time=t + dt, kind="seam" if s.kind in SEAM_KINDS else "segment_start",
                       text=f"{s.kind} {s.name}"))
            last_segment = seg
        if is_seam[seg]:
            seam_dq = jump_now if seam_dq is None else max(seam_dq, jump_now)
        prev_q = proprio.q
        if loggers:
            record = StepRecord(step=k, time=t + dt, q=proprio.q, qd=proprio.qd, target=np.asarray(target),
                                action=np.asarray(action), torque=torque, root_pos=proprio.root_pos,
                                root_quat=proprio.root_quat, body_pos=d.xpos[1:].copy(),
                                body_quat=d.xquat[1:].copy(), contacts=feet, ref_frame=ref.frame, segment=seg,
                                ref_q=ref.joint_pos, ref_root_pos=ref.root_pos, ref_root_quat=ref.root_quat)
            for log in loggers:
                log.step(record)
        cause = falls.condition(float(proprio.root_pos[2]), float(ref.root_pos[2]), bad, brief,
                                ref_low_z=partial(reference.lowest_z, ref.frame))
        fall = falls.update(t + dt, cause)
        if fall is not None:
            emit(Event(time=fall[0], kind="fall", text=fall[1]))
            break
    wall = time.perf_counter() - wall
    end_t = steps_done * dt
    fail_t = fall[0] if fall else (end_t if failure else None)
    outcomes = []
    for i, s in enumerate(reference.segments):
        seg_start_t = s.start_frame / reference.fps
        seg_end_t = (s.end_frame - 1) / reference.fps
        completed = fail_t is None or fail_t > seg_end_t
        reached = fail_t is None or fail_t > seg_start_t
        outcomes.append(SegmentOutcome(name=s.name, kind=s.kind, completed=bool(completed),
                                       mean_joint_error=float(seg_err[i] / seg_n[i]) if seg_n[i] else None,
                                       start_s=seg_start_t, end_s=seg_end_t, reached=bool(reached),
                                       dq_max=seg_dq[i] if seg_dq[i] >= 0 else None,
                                       entry_dq=seg_entry_dq[i] if seg_entry_dq[i] >= 0 else None))
    ran = errors[:steps_done]
    final_ref = reference.at(end_t)
    record_out = EpisodeRecord(
        asset=reference.name, tracker=spec.name, seed=config.seed, success=fall is None and failure is None,
        fall_time=fail_t, fall_cause=fall[1] if fall else failure, duration_s=end_t,
        reference_duration_s=reference.duration_s, mean_joint_error=float(ran.mean()) if steps_done else float("nan"),
        max_joint_error=float(ran.max()) if steps_done else float("nan"),
        root_drift_m=float(np.linalg.norm(proprio.root_pos[:2] - final_ref.root_pos[:2])),
        torque_mean_abs=torque_abs_sum / max(steps_done, 1), torque_max_abs=torque_abs_max,
        torque_saturation=saturated / max(steps_done, 1), seam_dq_max=seam_dq, segments=tuple(outcomes),
        events=tuple(events), wall_s=wall)
    for log in loggers:
        log.close(record_out)
    return record_out
