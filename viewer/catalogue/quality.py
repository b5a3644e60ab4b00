"""Quality flags of one asset's motion, from the project's own motion checks.

Ground penetration, foot skating and implausible accelerations are layer 6 of validation
(:func:`skillmotion_io.validation.motion_checks.check_motion`), edge glitches are
:func:`skillmotion_io.motion.glitches.find_edge_glitches`; both run here on the asset as stored. Two
flags have no check of their own elsewhere and are defined here, on the same forward
kinematics: floating (no collision geometry near the floor for longer than any flight phase
of a jump) and joint-limit contact (a joint held at its limit, where a tracker has no range
left to correct an error).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.kinematics import RobotKinematics
from skillmotion_io.model import SkillAsset
from skillmotion_io.motion.glitches import find_edge_glitches
from skillmotion_io.validation.motion_checks import check_motion

FLOAT_HEIGHT_M = 0.05  # every collision geometry higher than this above the floor (as deep as SKM509 allows below)
FLOAT_MIN_S = 1.0  # ... for longer than any jump's flight (0.6 s in the high jumps of the public clips): it hovers
LIMIT_MARGIN_RAD = 0.01  # within this of a joint limit counts as at the limit
LIMIT_MIN_S = 0.5  # ... for at least this long (a swing touching it on the way is not held there)
FLAGS = ("floating", "ground_penetration", "foot_skating", "joint_limit", "glitch")
MOTION_FLAG = {"SKM509": "ground_penetration", "SKM510": "foot_skating", "SKM511": "glitch"}


@dataclass(frozen=True)
class Flag(JsonRecord):
    name: str = field(metadata=codec(key="flag"))  # one of FLAGS
    message: str


def longest_run(mask: np.ndarray) -> tuple[int, int]:
    """Length and first index of the longest run of True (0, 0 for none)."""
    if not mask.any():
        return 0, 0
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.diff(padded)
    starts, stops = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    i = int(np.argmax(stops - starts))
    return int(stops[i] - starts[i]), int(starts[i])


def floating(lowest_z: np.ndarray, fps: float) -> Flag | None:
    """Every collision geometry above ``FLOAT_HEIGHT_M`` for longer than ``FLOAT_MIN_S``."""
    run, start = longest_run(lowest_z > FLOAT_HEIGHT_M)
    if run / fps < FLOAT_MIN_S:
        return None
    height = float(lowest_z[start:start + run].min())
    return Flag("floating", f"nothing within {FLOAT_HEIGHT_M} m of the floor for {run / fps:.2f} s from frame "
                            f"{start} (at least {height:.3f} m up)")


def joint_limit_contact(asset: SkillAsset) -> Flag | None:
    """A joint within ``LIMIT_MARGIN_RAD`` of its profile limit for at least ``LIMIT_MIN_S``."""
    traj = asset.trajectory
    profile = get_profile(asset.execution.embodiment)
    index = {n: i for i, n in enumerate(profile.joint_names)}
    cols = [(j, index[n]) for j, n in enumerate(traj.joint_names) if n in index]
    if not cols:
        return None
    q = np.asarray(traj.joint_pos, dtype=np.float64)[:, [j for j, _ in cols]]
    lo, hi = profile.lower[[p for _, p in cols]], profile.upper[[p for _, p in cols]]
    at = (q <= lo + LIMIT_MARGIN_RAD) | (q >= hi - LIMIT_MARGIN_RAD)
    worst = (0, 0, -1)
    for c in np.nonzero(at.any(axis=0))[0]:
        run, start = longest_run(at[:, c])
        worst = max(worst, (run, start, int(c)))
    run, start, col = worst
    if col < 0 or run / traj.fps < LIMIT_MIN_S:
        return None
    name = traj.joint_names[cols[col][0]]
    return Flag("joint_limit", f"{name} at its limit for {run / traj.fps:.2f} s from frame {start}")


def quality_flags(asset: SkillAsset, kinematics: RobotKinematics) -> list[Flag]:
    """Every flag the motion raises, in :data:`FLAGS` order, one message per finding."""
    traj = asset.trajectory
    flags: list[Flag] = []
    fk = kinematics.collision_fk(traj)
    lowest = np.minimum(fk.foot_low_z.min(axis=1), fk.other_low_z)
    found = floating(lowest, traj.fps)
    if found:
        flags.append(found)
    meta = asset.to_metadata()
    for f in check_motion(meta, dict(traj.arrays()), kinematics):
        flags.append(Flag(MOTION_FLAG[f.code], f"{f.code} {f.message}"))
    limit = joint_limit_contact(asset)
    if limit:
        flags.append(limit)
    trim = find_edge_glitches(np.asarray(traj.joint_pos), np.asarray(traj.root_pos))
    flags += [Flag("glitch", f"edge glitch: {why}") for why in trim.reasons]
    return sorted(flags, key=lambda f: FLAGS.index(f.name))


def flags_record(flags: list[Flag]) -> dict[str, Any]:
    return {"flags": sorted({f.name for f in flags}, key=FLAGS.index), "flag_notes": [f.message for f in flags]}
