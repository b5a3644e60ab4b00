"""RL-policy rollouts as SkillMotion assets: a policy is a motion source like a dataset.

A pretrained policy is rolled out in MuJoCo under a command schedule, and what is
kept is the body-state trajectory it produced (root pose, joint positions, foot
contacts), never its actions or weights. The trajectory is then normalised like any
clip (canonical joint order, 30 Hz, derived velocities) and goes through the same
admission gate as library clips, so downstream code cannot tell, and need not care,
which kind of source an asset came from; provenance says (source kind ``rl_policy``,
the policy file and its SHA-256, the command, the seed).

Simulation knows some things exactly that clips must infer: contacts come from
MuJoCo's floor contacts (confidence 1) and the floor is z = 0, so the clip is not
re-levelled (the levelling fit is recorded as a check: it should be ~0).
"""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from runner.execute import (
    DIVERGENCE_WARNINGS,
    MAX_JOINT_SPEED,
    _ContactClassifier,
    _proprio,
    initial_state,
)
from runner.falls import FallDetector
from runner.g1_constants import JOINT_NAMES
from runner.scene import build_scene
from runner.sources.schedule import CommandReference, CommandSchedule, describe
from runner.trackers.base import Tracker, TrackerSpec
from skillmotion_io import rotations
from skillmotion_io.admission import TrackabilityCheck, admit, load_trackability_check
from skillmotion_io.build import make_asset, make_trajectory
from skillmotion_io.converters.resample import resample_linear, resample_quat, target_times
from skillmotion_io.errors import ConversionError, SkillMotionError, UsageError
from skillmotion_io.ground import fit_ground
from skillmotion_io.kinematics import kinematics_for
from skillmotion_io.library.batch import run_into_library
from skillmotion_io.model import CANONICAL_FPS, Admission, Evidence, Provenance, SkillAsset
from skillmotion_io.model.execution import utc_now
from skillmotion_io.profiles import CANONICAL_PROFILE, get_profile
from skillmotion_io.version import LIBRARY_VERSION

DEFAULT_POLICY = "holosoma-loco"
CONVERTER = "skillmotion.rl_policy"
SOURCE_KIND = "rl_policy"
DEFAULT_SET = Path(__file__).with_name("loco_rollouts.json")
SET_FORMAT = "skillmotion.rollout-set"
JOINT_NOISE_RAD = 0.01  # std of the seeded initial joint noise: rollouts differ by seed, not by chance
# The initial state hangs 1 mm above the floor (runner.execute.initial_state); the policy
# stands this long, unrecorded, so the first frame has both feet loaded (measured: one
# foot touches after 20 ms, both after 40 ms).
SETTLE_S = 0.1
SPEED_SKIP_S = 0.5  # achieved speeds skip the first 0.5 s of each moving piece: the gait starting up


@dataclass(frozen=True, eq=False)
class PolicySource:
    """A policy that produces PD targets from proprioception and a command, with its weights file.

    ``policy`` is any :class:`runner.trackers.base.Tracker`; its ``spec`` gives the physics
    dt, decimation (control rate), PD gains, effort limits, armature and default pose the
    rollout uses. The command reaches it through the reference it is reset with, a
    :class:`runner.sources.schedule.CommandReference`: ``reset(reference, proprio)`` once,
    then ``act(t, proprio) -> (pd_targets, raw_action)`` every control step, where
    ``reference.at(t).root_lin_vel[:2]`` is (vx, vy) in the heading frame and
    ``reference.at(t).root_ang_vel[2]`` the yaw rate (also ``reference.command(t)``).

    - holosoma LOCO (built in) reads it so already, unchanged.
    - Your own ONNX/TorchScript policy without Python: a declarative spec
      (``runner/trackers/declarative.py``) whose observation uses ``ref_root_lin_vel_local_xy``
      for (vx, vy) and ``ref_yaw_rate_local`` for the yaw rate. The declarative terms have
      no gait clock, so a policy that needs phase inputs (as LOCO does) needs a Tracker
      subclass instead.

    ``policy_file`` is hashed into provenance; ``name`` is how :meth:`named` builds the
    source again (worker processes do).
    """

    policy: Tracker
    policy_file: Path
    dataset: str
    licence: str | None = None
    name: str = ""

    @property
    def spec(self) -> TrackerSpec:
        return self.policy.spec

    @cached_property
    def sha256(self) -> str:
        from skillmotion_io.assets.manager import sha256_of

        return sha256_of(self.policy_file)

    @classmethod
    def named(cls, name: str = DEFAULT_POLICY, policy_path: Path | None = None) -> PolicySource:
        """A registered tracker (e.g. ``holosoma-loco``) or a declarative spec file (``.json``)."""
        from runner.trackers import is_spec_file, make_tracker

        policy = make_tracker(name, policy_path)
        licence = None
        if policy_path is not None:
            file = Path(policy_path)
        elif is_spec_file(name):
            from runner.trackers.declarative import resolve_policy

            doc = json.loads(Path(name).read_text())
            file = resolve_policy(doc["policy"], Path(name))
        elif name.startswith("holosoma-"):
            from runner.trackers.holosoma import PACKAGE, POLICY_FILES
            from skillmotion_io.assets import asset_path
            from skillmotion_io.assets.manager import get_package

            file, licence = asset_path(PACKAGE, POLICY_FILES[name]), get_package(PACKAGE).licence
        else:
            raise UsageError(f"tracker {name!r} has no known policy file: pass policy_path", field="policy")
        return cls(policy=policy, policy_file=file, dataset=policy.spec.name, licence=licence, name=name)


@lru_cache(maxsize=4)
def cached_source(name: str = DEFAULT_POLICY, policy_path: str | None = None) -> PolicySource:
    """One source per process: loading a policy session takes longer than a short rollout."""
    return PolicySource.named(name, Path(policy_path) if policy_path else None)


@dataclass(frozen=True, eq=False)
class Recording:
    """What one rollout produced, at the control rate (frame 0 is the settled standing state)."""

    control_dt: float
    root_pos: np.ndarray  # (N, 3) world
    root_quat: np.ndarray  # (N, 4) w,x,y,z
    joint_pos: np.ndarray  # (N, J) in runner.g1_constants.JOINT_NAMES order
    contacts: np.ndarray  # (N, 2) left, right foot touching the floor
    fell: bool = False
    fall_time_s: float | None = None  # on the recording's clock
    fall_cause: str | None = None
    failure: str | None = None  # physics divergence or non-finite targets

    @property
    def num_frames(self) -> int:
        return int(self.root_pos.shape[0])

    @property
    def duration_s(self) -> float:
        return (self.num_frames - 1) * self.control_dt

    @property
    def ok(self) -> bool:
        return not self.fell and self.failure is None


def simulate(source: PolicySource, schedule: CommandSchedule, seed: int = 0, *,
             joint_noise_rad: float = JOINT_NOISE_RAD, settle_s: float = SETTLE_S) -> Recording:
    """Roll ``source``'s policy out under ``schedule`` from the default standing pose.

    The loop is the runner's (``runner.execute.run_episode``): same scene, initial state
    (default pose plus seeded joint noise, lowest geometry 1 mm above the floor), PD
    actuators, divergence and fall checks, so a rollout is an episode of the same
    physics. A fall or divergence ends it; what was recorded is kept and marked.
    """
    spec = source.spec
    if spec.kinematic:
        raise UsageError(f"{spec.name} sets the state kinematically: it is not a policy to roll out",
                         field="policy")
    scene = build_scene(spec.scene_config())
    m, d = scene.model, scene.new_data()
    dt = spec.control_dt
    settle_steps = int(round(settle_s / dt))
    reference = CommandReference(schedule, np.array(spec.default_pose), standing_height_m=1.0,
                                 offset_s=settle_steps * dt)
    initial_state(scene, d, reference, np.random.default_rng(seed), joint_noise_rad)  # type: ignore[arg-type]
    reference.standing_height_m = float(d.qpos[2])  # what ref_root_height terms and the fall check see
    contacts = _ContactClassifier(scene)
    falls = FallDetector(control_dt=dt)
    proprio = _proprio(scene, d)
    source.policy.reset(reference, proprio)  # type: ignore[arg-type]  # duck-types runner.reference.Reference
    pos, quat, q, feet_log = [], [], [], []

    def record(feet: np.ndarray) -> None:
        pos.append(d.qpos[0:3].copy())
        quat.append(d.qpos[3:7].copy())
        q.append(d.qpos[scene.joint_qpos].copy())
        feet_log.append(feet)

    if settle_steps == 0:
        record(contacts.classify(d)[0])
    n_steps = settle_steps + int(round(schedule.duration_s / dt))
    fall: tuple[float, str] | None = None
    failure = None
    for k in range(n_steps):
        t = k * dt
        target, _ = source.policy.act(t, proprio)
        if not np.isfinite(target).all():
            failure = "non-finite PD targets"
            break
        d.ctrl[:] = target
        mujoco.mj_step(m, d, nstep=spec.decimation)
        warned = [w.name.removeprefix("mjWARN_") for w in DIVERGENCE_WARNINGS if d.warning[int(w)].number > 0]
        if warned or not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()) \
                or np.abs(d.qvel[6:]).max() > MAX_JOINT_SPEED:
            failure = "physics diverged" + (f" ({', '.join(warned)})" if warned else "")
            break
        proprio = _proprio(scene, d)
        feet, bad, brief = contacts.classify(d)
        if k + 1 >= settle_steps:
            record(feet)
        fall = falls.update(t + dt, falls.condition(float(proprio.root_pos[2]), reference.standing_height_m,
                                                    bad, brief))
        if fall is not None:
            break
    if not pos:
        raise ConversionError(f"rollout ended during the {settle_s} s settle: {failure or fall}")
    return Recording(control_dt=dt, root_pos=np.array(pos), root_quat=np.array(quat), joint_pos=np.array(q),
                     contacts=np.array(feet_log, dtype=np.float64), fell=fall is not None,
                     fall_time_s=None if fall is None else round(fall[0] - settle_steps * dt, 6),
                     fall_cause=None if fall is None else fall[1], failure=failure)


def achieved_velocity(rec: Recording, schedule: CommandSchedule) -> dict[str, Any]:
    """Mean heading-frame velocity and yaw rate achieved per moving piece, and their time-weighted mean.

    Each piece counts after its first ``SPEED_SKIP_S`` (the gait starting up); a schedule
    with no moving piece is measured over the whole recording (its drift). Velocities
    are the root's planar steps rotated into its own heading, so sway averages out.
    """
    dt = rec.control_dt
    windows = [(a, b, p.vector) for a, b, p in schedule.moving_windows()] or [(0.0, rec.duration_s, np.zeros(3))]
    yaw = np.unwrap(rotations.yaw(rec.root_quat))
    step_v = np.diff(rec.root_pos[:, :2], axis=0) / dt
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    local = np.stack([c * step_v[:, 0] + s * step_v[:, 1], -s * step_v[:, 0] + c * step_v[:, 1]], axis=1)
    pieces: list[dict[str, Any]] = []
    for a, b, cmd in windows:
        skip = SPEED_SKIP_S if b - a > 2 * SPEED_SKIP_S and cmd.any() else 0.0
        i0, i1 = int(round((a + skip) / dt)), min(int(round(b / dt)), rec.num_frames - 1)
        if i1 <= i0:
            continue  # the rollout ended (fell) before this piece
        span = (i1 - i0) * dt
        got = [*local[i0:i1].mean(axis=0), (yaw[i1] - yaw[i0]) / span]
        pieces.append({"start_s": round(a, 6), "end_s": round(b, 6), "window_s": round(span, 6),
                       "commanded": dict(zip(("vx", "vy", "yaw_rate"), (float(x) for x in cmd))),
                       "achieved": dict(zip(("vx", "vy", "yaw_rate"), (round(float(x), 4) for x in got)))})
    total = sum(p["window_s"] for p in pieces)
    mean = {k: (round(sum(p["achieved"][k] * p["window_s"] for p in pieces) / total, 4) if total else None)
            for k in ("vx", "vy", "yaw_rate")}
    return {**mean, "window_s": round(total, 3), "pieces": pieces,
            "total_yaw_change_rad": round(float(yaw[-1] - yaw[0]), 4)}


def to_asset(rec: Recording, schedule: CommandSchedule, source: PolicySource, *, name: str, seed: int,
             joint_noise_rad: float = JOINT_NOISE_RAD, settle_s: float = SETTLE_S, label: str | None = None,
             aliases: tuple[str, ...] | None = None) -> SkillAsset:
    """The recording as a canonical 30 Hz asset (not yet admitted)."""
    src_fps = 1.0 / rec.control_dt
    times = target_times(rec.num_frames, src_fps, CANONICAL_FPS)
    if times.shape[0] < 2:
        raise ConversionError(f"rollout {name} lasted {rec.duration_s:.2f} s: too short for an asset "
                              f"({rec.failure or rec.fall_cause})")
    names = get_profile(CANONICAL_PROFILE).joint_names
    order = [JOINT_NAMES.index(n) for n in names]
    contacts = (resample_linear(rec.contacts, src_fps, times) >= 0.5).astype(np.float64)
    traj = make_trajectory(fps=CANONICAL_FPS, joint_names=names,
                           joint_pos=resample_linear(rec.joint_pos[:, order], src_fps, times),
                           root_pos=resample_linear(rec.root_pos, src_fps, times),
                           root_quat_wxyz=resample_quat(rec.root_quat, src_fps, times),  # slerp, never per component
                           contacts=contacts, contact_confidence=np.ones_like(contacts))
    fit = fit_ground(kinematics_for(CANONICAL_PROFILE).collision_fk(traj), CANONICAL_FPS)
    auto_label, auto_aliases, tags = describe(schedule)
    prov = Provenance(
        source_kind=SOURCE_KIND, converter=CONVERTER, converter_version=LIBRARY_VERSION, dataset=source.dataset,
        original_file=source.policy_file.name, original_sha256=source.sha256, licence=source.licence,
        created=utc_now(), source_fps=src_fps, source_frame_range=(0, rec.num_frames),
        details={
            "command_schedule": schedule.to_list(), "command_frame": "heading (x forward, y left), yaw rate ccw",
            "seed": seed, "joint_noise_rad": joint_noise_rad, "settle_s": settle_s,
            "policy": {**source.spec.to_dict(), "source": source.name or source.spec.name},
            "control_rate_hz": round(src_fps, 6), "fell": rec.fell, "fall_time_s": rec.fall_time_s,
            "fall_cause": rec.fall_cause, "physics_failure": rec.failure,
            "recorded_duration_s": round(rec.duration_s, 6), "scheduled_duration_s": schedule.duration_s,
            "contacts": "simulation: MuJoCo contacts of the foot bodies with the floor",
            "ground_levelling": {**fit.to_dict(), "applied": False,
                                 "why": "the simulated floor is z = 0; the fit is kept as a check"},
            "achieved": achieved_velocity(rec, schedule),
        })
    return make_asset(asset_id=f"rl/{source.dataset}/{name}", trajectory=traj, label=label or auto_label,
                      aliases=auto_aliases if aliases is None else aliases, provenance=prov, tags=tags)


def rollout(schedule: CommandSchedule, seed: int = 0, *, source: PolicySource | None = None,
            name: str | None = None, joint_noise_rad: float = JOINT_NOISE_RAD, settle_s: float = SETTLE_S,
            label: str | None = None, aliases: tuple[str, ...] | None = None) -> SkillAsset:
    """Run the policy (default: holosoma LOCO) under ``schedule`` and return the asset it produced.

    The same ``seed`` gives the same trajectory. A fall is kept in the asset
    (``provenance.details.fell``); :func:`admit_rollout` quarantines it.
    """
    source = source or cached_source()
    rec = simulate(source, schedule, seed, joint_noise_rad=joint_noise_rad, settle_s=settle_s)
    name = name or f"{describe(schedule)[0].replace(' ', '-')}-seed{seed}"
    return to_asset(rec, schedule, source, name=name, seed=seed, joint_noise_rad=joint_noise_rad,
                    settle_s=settle_s, label=label, aliases=aliases)


def admit_rollout(asset: SkillAsset, trackability: TrackabilityCheck | None = None) -> SkillAsset:
    """The library's gate (``admit(..., motion=True)``) plus the one fact the trajectory cannot show.

    A rollout in which the policy fell or the physics diverged is a valid trajectory of a
    failure, not a skill: it is quarantined with the outcome as evidence (and not sent
    to the trackability check, which could only fail it more slowly).
    """
    details = asset.semantic.provenance.details
    failed = bool(details.get("fell")) or details.get("physics_failure") is not None
    gated = admit(asset, motion=True, trackability=None if failed else trackability)
    measured = {k: details.get(k) for k in ("fell", "fall_time_s", "fall_cause", "physics_failure",
                                            "recorded_duration_s", "scheduled_duration_s")}
    outcome = Evidence(check="rollout_outcome", result="fail" if failed else "pass", tool=CONVERTER,
                       tool_version=LIBRARY_VERSION, time=utc_now(), measured=measured)
    adm = gated.execution.admission
    reasons = adm.reasons
    status = adm.status
    if failed:
        what = (f"the policy fell at {details.get('fall_time_s')} s ({details.get('fall_cause')})"
                if details.get("fell") else f"the rollout failed: {details.get('physics_failure')}")
        reasons = tuple(r for r in reasons if not r.startswith("repaired:")) + (what,)
        status = "quarantined"
    admission = Admission(status=status, evidence=(*adm.evidence, outcome), reasons=reasons)
    return gated.replace(execution=replace(gated.execution, admission=admission))


# -- rollout sets ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class RolloutSpec:
    """One named, seeded rollout of a set."""

    name: str
    schedule: CommandSchedule
    seed: int
    joint_noise_rad: float = JOINT_NOISE_RAD
    label: str | None = None
    aliases: tuple[str, ...] | None = None


@dataclass(frozen=True)
class RolloutSet:
    policy: str
    rollouts: tuple[RolloutSpec, ...]
    settle_s: float = SETTLE_S
    description: str = ""


def load_rollout_set(path: str | Path | None = None) -> RolloutSet:
    """A rollout set file (default: the fixed LOCO set beside this module).

    Format: ``{"format": "skillmotion.rollout-set", "version": 1, "policy": NAME,
    "joint_noise_rad": 0.01, "settle_s": 0.1, "rollouts": [{"name", "seed",
    "stand_start_s", "commands": [{"duration_s", "vx", "vy", "yaw_rate"}], "stand_end_s",
    optional "label", "aliases", "joint_noise_rad"}]}``.
    """
    where = Path(path) if path is not None else DEFAULT_SET
    try:
        doc = json.loads(where.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise UsageError(f"cannot read rollout set: {exc}", path=str(where)) from None
    if doc.get("format") != SET_FORMAT:
        raise UsageError(f"not a rollout set (format is not {SET_FORMAT!r})", path=str(where), field="format")
    noise = float(doc.get("joint_noise_rad", JOINT_NOISE_RAD))
    specs, seen = [], set()
    for i, r in enumerate(doc.get("rollouts", [])):
        try:
            spec = RolloutSpec(name=str(r["name"]), schedule=CommandSchedule.from_dict(r), seed=int(r["seed"]),
                               joint_noise_rad=float(r.get("joint_noise_rad", noise)), label=r.get("label"),
                               aliases=tuple(r["aliases"]) if "aliases" in r else None)
        except (KeyError, TypeError, ValueError, UsageError) as exc:
            raise UsageError(f"rollout {i}: {exc}", path=str(where), field=f"rollouts/{i}") from None
        if spec.name in seen:
            raise UsageError(f"rollout name {spec.name!r} given twice", path=str(where), field=f"rollouts/{i}")
        seen.add(spec.name)
        specs.append(spec)
    policy = str(doc.get("policy", DEFAULT_POLICY))
    if policy.endswith(".json") and not Path(policy).is_absolute():
        policy = str(where.parent / policy)
    return RolloutSet(policy=policy, rollouts=tuple(specs), settle_s=float(doc.get("settle_s", SETTLE_S)),
                      description=str(doc.get("description", "")))


@dataclass(frozen=True)
class RolloutJob:
    """One rollout to run in a worker: everything picklable (the policy is rebuilt there)."""

    spec: RolloutSpec
    policy: str = DEFAULT_POLICY
    policy_path: str | None = None
    settle_s: float = SETTLE_S
    trackability: str | None = None


@dataclass
class RolloutResult:
    name: str
    asset: SkillAsset | None = None
    error: str | None = None
    seconds: float = 0.0


@lru_cache(maxsize=2)
def _trackability(name: str) -> TrackabilityCheck:
    return load_trackability_check(name)


def run_rollout_job(job: RolloutJob) -> RolloutResult:
    """Roll out, convert and admit one rollout; never raises for a rollout's own failure."""
    started = time.perf_counter()
    result = RolloutResult(name=job.spec.name)
    try:
        source = cached_source(job.policy, job.policy_path)
        s = job.spec
        asset = rollout(s.schedule, s.seed, source=source, name=s.name, joint_noise_rad=s.joint_noise_rad,
                        settle_s=job.settle_s, label=s.label, aliases=s.aliases)
        result.asset = admit_rollout(asset, _trackability(job.trackability) if job.trackability else None)
    except SkillMotionError as exc:
        result.error = f"{exc.code} {exc.message}"
    except Exception as exc:  # a policy or physics bug must cost one rollout, not the set
        result.error = f"SKM701 unexpected {type(exc).__name__}: {exc}"
    result.seconds = time.perf_counter() - started
    return result


def select_rollouts(rollouts: Iterable[RolloutSpec], only: Iterable[str] | None) -> list[RolloutSpec]:
    """The rollouts whose names match any of ``only`` (names or globs; all when empty)."""
    import fnmatch

    specs = list(rollouts)
    if not only:
        return specs
    patterns = list(only)
    chosen = [s for s in specs if any(fnmatch.fnmatchcase(s.name, p) for p in patterns)]
    unmatched = [p for p in patterns if not any(fnmatch.fnmatchcase(s.name, p) for s in specs)]
    if unmatched:
        raise UsageError(f"no rollout named {unmatched[0]!r} in the set", field="only")
    return chosen


def _reason_key(reason: str) -> str:
    """A reason without its measurements, to count alike ones (``SKM510 trajectory.joint_pos``, ``fell``)."""
    if reason.startswith("the policy fell"):
        return "the policy fell"
    return reason.split(":", 1)[0]


@dataclass
class RolloutReport:
    """What :func:`convert_rollouts` did: counts, and per rollout its status, reasons and speeds."""

    library: str
    seconds: float
    results: list[RolloutResult] = field(default_factory=list)

    def counts(self) -> Counter:
        return Counter(r.asset.status if r.asset else "failed" for r in self.results)

    def to_dict(self) -> dict[str, Any]:
        c = self.counts()
        rows = []
        for r in self.results:
            row: dict[str, Any] = {"name": r.name, "seconds": round(r.seconds, 3)}
            if r.asset is None:
                row.update(status="failed", error=r.error)
            else:
                details = r.asset.semantic.provenance.details
                row.update(id=r.asset.id, status=r.asset.status, label=r.asset.semantic.label,
                           reasons=list(r.asset.execution.admission.reasons),
                           duration_s=round(r.asset.trajectory.duration_s, 3), fell=details["fell"],
                           commands=[{k: v for k, v in p.items() if k != "start_s" and (v or k == "duration_s")}
                                     for p in details["command_schedule"]],
                           achieved=details["achieved"])
                tracking = [e for e in r.asset.execution.admission.evidence if e.check == "physical_trackability"]
                if tracking:
                    row["tracking"] = {"result": tracking[0].result, **tracking[0].measured}
            rows.append(row)
        return {"library": self.library, "seconds": round(self.seconds, 3), "rollouts": len(self.results),
                "admitted": c.get("admitted", 0), "repaired": c.get("repaired", 0),
                "quarantined": c.get("quarantined", 0), "failed": c.get("failed", 0),
                "reasons": dict(Counter(_reason_key(reason) for r in self.results if r.asset
                                        for reason in r.asset.execution.admission.reasons)),
                "assets": rows}


def convert_rollouts(path_or_default: str | Path | None, library: str | Path, *, workers: int = 1,
                     trackability: str | None = None, only: Iterable[str] | None = None,
                     policy: str | None = None, policy_path: str | Path | None = None,
                     on_done: Callable[[RolloutResult], None] | None = None) -> RolloutReport:
    """Run a rollout set (``None``: the fixed LOCO set), admit each asset and add it to ``library``.

    Every asset goes through :func:`admit_rollout` (the library gate with motion checks,
    plus the fall check; ``trackability`` names a registered physical check such as
    ``twist2``). Quarantined assets are stored too, with their reasons, as the convert
    command does. ``workers > 1`` runs rollouts in processes
    (``skillmotion_io.executor``). Ids are deterministic, so a rerun replaces.
    """
    started = time.perf_counter()
    rset = load_rollout_set(path_or_default)
    specs = select_rollouts(rset.rollouts, only)
    policy_name = policy or rset.policy
    if trackability:
        load_trackability_check(trackability)  # an unknown name is a usage error before any work
    cached_source(policy_name, str(policy_path) if policy_path else None)  # fetch the policy once, here
    jobs = [RolloutJob(spec=s, policy=policy_name, policy_path=str(policy_path) if policy_path else None,
                       settle_s=rset.settle_s, trackability=trackability) for s in specs]
    report = RolloutReport(library=str(library), seconds=0.0)
    report.results = run_into_library(library, run_rollout_job, jobs,
                                      assets_of=lambda r: [r.asset] if r.asset is not None else [],
                                      workers=workers, on_done=on_done)
    order = {s.name: i for i, s in enumerate(specs)}
    report.results.sort(key=lambda r: order[r.name])
    report.seconds = time.perf_counter() - started
    return report
