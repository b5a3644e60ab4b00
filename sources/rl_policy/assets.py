"""A rollout's recording as a SkillMotion asset, and the gate it goes through.

What is kept is the body-state trajectory the policy produced (root pose, joint
positions, foot contacts), never its actions or weights. It is normalised like any
clip (canonical joint order, 30 Hz, derived velocities) and admitted by the same
gate as library clips, so downstream code cannot tell, and need not care, which kind
of source an asset came from; provenance says (source kind ``rl_policy``, the policy
file and its SHA-256, the command, the seed). The simulated floor is z = 0, so the
clip is not re-levelled (the levelling fit is recorded as a check: it should be ~0).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from skillmotion_io.converters.resample import resample_linear, resample_quat, target_times
from skillmotion_io.core.errors import ConversionError
from skillmotion_io.embodiment_profiles import CANONICAL_PROFILE, get_profile
from skillmotion_io.ingest.admission import Trackability, admit_many
from skillmotion_io.kinematics import kinematics_for
from skillmotion_io.model import CANONICAL_FPS, Admission, Evidence, Provenance, SkillAsset
from skillmotion_io.model.execution import utc_now
from skillmotion_io.motion.build import make_asset, make_trajectory
from skillmotion_io.motion.ground import fit_ground
from skillmotion_io.version import LIBRARY_VERSION
from skillmotion_runner.g1_constants import JOINT_NAMES
from skillmotion_sources.rl_policy.policy import PolicySource, cached_source
from skillmotion_sources.rl_policy.schedule import CommandSchedule, describe
from skillmotion_sources.rl_policy.simulate import (
    JOINT_NOISE_RAD,
    SETTLE_S,
    Recording,
    achieved_velocity,
    simulate,
)

CONVERTER = "skillmotion.rl_policy"
SOURCE_KIND = "rl_policy"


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
    name = rollout_name(schedule, seed, name)
    return to_asset(rec, schedule, source, name=name, seed=seed, joint_noise_rad=joint_noise_rad,
                    settle_s=settle_s, label=label, aliases=aliases)


def rollout_name(schedule: CommandSchedule, seed: int, name: str | None = None) -> str:
    """The rollout's name: the one given, else its label and seed (``walk-forward-seed3``)."""
    return name or f"{describe(schedule)[0].replace(' ', '-')}-seed{seed}"


def admit_rollout(asset: SkillAsset, trackability: Trackability | None = None) -> SkillAsset:
    """The library's gate (``admit(..., motion=True)``) plus the one fact the trajectory cannot show.

    A rollout in which the policy fell or the physics diverged is a valid trajectory of a
    failure, not a skill: it is quarantined with the outcome as evidence (and not sent
    to the trackability check, which could only fail it more slowly).
    """
    return admit_rollouts([asset], trackability)[0]


def _failed(asset: SkillAsset) -> bool:
    details = asset.semantic.provenance.details
    return bool(details.get("fell")) or details.get("physics_failure") is not None


def admit_rollouts(assets: list[SkillAsset], trackability: Trackability | None = None) -> list[SkillAsset]:
    """:func:`admit_rollout` for many assets: those the check sees go through it together (the runner's
    check executes them as lockstep batches)."""
    failed = [_failed(a) for a in assets]
    gated: list[SkillAsset | None] = [None] * len(assets)
    for bad, check in ((False, trackability), (True, None)):
        idx = [i for i, f in enumerate(failed) if f is bad]
        for i, g in zip(idx, admit_many([assets[i] for i in idx], motion=True, trackability=check)):
            gated[i] = g
    return [_with_outcome(g, f) for g, f in zip(gated, failed) if g is not None]


def _with_outcome(gated: SkillAsset, failed: bool) -> SkillAsset:
    details = gated.semantic.provenance.details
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

