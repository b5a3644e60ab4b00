"""Layer 4: the asset against its embodiment profile."""

from __future__ import annotations

from typing import Any

import numpy as np

from skillmotion_io.core.errors import ProfileError
from skillmotion_io.core.findings import Finding
from skillmotion_io.embodiment_profiles import EmbodimentProfile, get_profile

JOINT_LIMIT_TOLERANCE = 1e-3  # rad; numerical noise, not motion


def load_profile(meta: dict[str, Any]) -> tuple[EmbodimentProfile | None, list[Finding]]:
    name = meta["execution"]["embodiment"]
    try:
        return get_profile(name), []
    except ProfileError as exc:
        return None, [Finding.make("SKM401", "execution.embodiment", exc.message, name)]


def check_embodiment(meta: dict[str, Any], arrays: dict[str, np.ndarray],
                     profile: EmbodimentProfile) -> list[Finding]:
    out: list[Finding] = []
    names = tuple(meta["trajectory"]["joint_names"])
    if names != profile.joint_names:
        mismatches = [i for i, (a, b) in enumerate(zip(names, profile.joint_names)) if a != b]
        detail = (f"first difference at index {mismatches[0]}: {names[mismatches[0]]!r} where the profile "
                  f"has {profile.joint_names[mismatches[0]]!r}" if mismatches
                  else f"{len(names)} joints; profile {profile.name} has {profile.num_joints}")
        out.append(Finding.make("SKM402", "trajectory.joint_names",
                                f"joint names do not match profile {profile.name}: {detail}",
                                {"count": len(names), "first_mismatch": mismatches[0] if mismatches else None}))
        return out  # limits are per joint name: meaningless if the order is wrong

    bad_bodies = [b for b in meta["trajectory"]["contact_bodies"] if profile.body_names
                  and b not in profile.body_names]
    bad_locked = [j for j in meta["execution"].get("locked_joints", []) if j not in profile.joint_names]
    if bad_bodies or bad_locked:
        out.append(Finding.make("SKM405", "trajectory.contact_bodies" if bad_bodies else "execution.locked_joints",
                                f"not in profile {profile.name}: {', '.join(bad_bodies + bad_locked)}",
                                bad_bodies + bad_locked))

    q = arrays.get("joint_pos")
    if q is not None:
        below = profile.lower - q
        above = q - profile.upper
        excess = np.maximum(below, above)
        worst = float(excess.max())
        if worst > JOINT_LIMIT_TOLERANCE:
            frame, joint = np.unravel_index(int(np.argmax(excess)), excess.shape)
            count = int((excess > JOINT_LIMIT_TOLERANCE).sum())
            out.append(Finding.make(
                "SKM403", "trajectory.joint_pos",
                f"{count} values outside joint limits; worst {names[joint]} at frame {frame} by {worst:.4f} rad "
                f"(limits [{profile.lower[joint]:g}, {profile.upper[joint]:g}])",
                {"count": count, "max_excess_rad": worst, "joint": names[joint], "frame": int(frame)}))
    qd = arrays.get("joint_vel")
    if qd is not None:
        ratio = np.abs(qd) / profile.velocity_limits
        if float(ratio.max()) > 1.0:
            frame, joint = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
            out.append(Finding.make(
                "SKM404", "trajectory.joint_vel",
                f"{names[joint]} reaches {abs(float(qd[frame, joint])):.2f} rad/s at frame {frame}; "
                f"limit {profile.velocity_limits[joint]:g} rad/s",
                {"joint": names[joint], "frame": int(frame), "speed": abs(float(qd[frame, joint]))}))
    return out
