"""Layer 5: derived quantities agree with what they derive from; ranges; boundaries."""

from __future__ import annotations

from typing import Any

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.core.findings import Finding

# Stored velocities must be a first-order finite difference of the positions:
# central (the spec's definition, what converters write), forward or backward (a
# half-frame shift that some datasets use). The error is taken against the closest
# of the three, so a time shift is accepted while a wrong scale, wrong units, zeros
# or a wrong column order are not. One-sided differences were measured at up to
# 0.53 relative RMS from central ones on fast real clips at 30 Hz, which is why a
# comparison with central differences alone cannot be tight.
VELOCITY_RELATIVE_TOLERANCE = 0.25
VELOCITY_ABSOLUTE_FLOOR = 0.05  # rad/s or m/s: near-static clips
BOUNDARY_PROFILE_TOLERANCE = 1e-4


def difference_variants(x: np.ndarray, dt: float) -> dict[str, np.ndarray]:
    """Central, forward and backward differences of ``x`` along time (same length)."""
    step = np.diff(x, axis=0) / dt
    return {"central": np.gradient(x, dt, axis=0),
            "forward": np.concatenate([step, step[-1:]], axis=0),
            "backward": np.concatenate([step[:1], step], axis=0)}


def angular_difference_variants(quat_wxyz: np.ndarray, dt: float) -> dict[str, np.ndarray]:
    """World angular velocity from central, forward and backward relative rotations."""
    rel = rotations.quat_mul(quat_wxyz[1:], rotations.quat_conj(quat_wxyz[:-1]))
    step = rotations.quat_to_rotvec(rel) / dt
    return {"central": rotations.angular_velocity_world(quat_wxyz, dt),
            "forward": np.concatenate([step, step[-1:]], axis=0),
            "backward": np.concatenate([step[:1], step], axis=0)}


def _relative_rms(stored: np.ndarray, derived: np.ndarray) -> tuple[float, float, int]:
    """RMS error over interior frames, the derived signal's RMS, and the worst column."""
    inner = slice(1, -1) if stored.shape[0] > 2 else slice(None)
    err = (stored - derived)[inner]
    rms_err = float(np.sqrt(np.mean(err**2)))
    scale = float(np.sqrt(np.mean(derived[inner] ** 2)))
    worst_col = int(np.argmax(np.sqrt(np.mean(err**2, axis=0)))) if err.ndim == 2 else 0
    return rms_err, scale, worst_col


def _velocity_finding(code: str, field: str, what: str, stored: np.ndarray,
                      variants: dict[str, np.ndarray], names: list[str] | None = None) -> list[Finding]:
    scored = {kind: _relative_rms(stored, derived) for kind, derived in variants.items()}
    kind = min(scored, key=lambda k: scored[k][0] - (VELOCITY_RELATIVE_TOLERANCE * scored[k][1]))
    rms_err, scale, worst = scored[kind]
    limit = VELOCITY_RELATIVE_TOLERANCE * scale + VELOCITY_ABSOLUTE_FLOOR
    if rms_err <= limit:
        return []
    measured = {"rms_error": rms_err, "rms_derived": scale, "limit": limit, "closest_difference": kind,
                "relative_error": rms_err / scale if scale > 0 else None}
    if names:
        measured["worst_column"] = names[worst]
    return [Finding.make(code, field, f"{what}: RMS difference {rms_err:.4g} from the closest finite difference "
                         f"of positions ({kind}) exceeds {limit:.4g} ({VELOCITY_RELATIVE_TOLERANCE:g} x RMS "
                         f"{scale:.4g} + {VELOCITY_ABSOLUTE_FLOOR:g})", measured)]


def check_consistency(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> list[Finding]:
    traj = meta["trajectory"]
    dt = 1.0 / float(traj["fps"])
    out: list[Finding] = []
    q, qd = arrays.get("joint_pos"), arrays.get("joint_vel")
    if q is not None and qd is not None and q.shape[0] >= 2:
        out += _velocity_finding("SKM501", "trajectory.joint_vel", "joint velocities", qd.astype(np.float64),
                                 difference_variants(q.astype(np.float64), dt), list(traj["joint_names"]))
    quat = arrays.get("root_quat")
    quat_wxyz = (rotations.quat_normalize(rotations.to_wxyz(quat.astype(np.float64), traj["quaternion_order"]))
                 if quat is not None else None)

    def to_world(v: np.ndarray, frame: str) -> np.ndarray | None:
        if frame == "world":
            return v
        return rotations.quat_rotate(quat_wxyz, v) if quat_wxyz is not None else None

    pos, lin = arrays.get("root_pos"), arrays.get("root_lin_vel")
    if pos is not None and lin is not None and pos.shape[0] >= 2:
        lin_w = to_world(lin.astype(np.float64), traj["root_lin_vel_frame"])
        if lin_w is not None:
            out += _velocity_finding("SKM502", "trajectory.root_lin_vel", "root linear velocity", lin_w,
                                     difference_variants(pos.astype(np.float64), dt), ["x", "y", "z"])
    ang = arrays.get("root_ang_vel")
    if quat_wxyz is not None and ang is not None and quat_wxyz.shape[0] >= 2:
        ang_w = to_world(ang.astype(np.float64), traj["root_ang_vel_frame"])
        if ang_w is not None:
            out += _velocity_finding("SKM503", "trajectory.root_ang_vel", "root angular velocity", ang_w,
                                     angular_difference_variants(quat_wxyz, dt), ["x", "y", "z"])
    for name, code in (("contacts", "SKM504"), ("contact_confidence", "SKM505")):
        arr = arrays.get(name)
        if arr is not None and (arr.min() < 0.0 or arr.max() > 1.0):
            bad = int(((arr < 0) | (arr > 1)).sum())
            out.append(Finding.make(code, f"trajectory.{name}",
                                    f"{bad} values outside [0, 1] (min {float(arr.min()):g}, max {float(arr.max()):g})",
                                    {"count": bad, "min": float(arr.min()), "max": float(arr.max())}))
    return out


def check_boundaries(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> list[Finding]:
    """SKM506-SKM508, SKM515 and SKM517 for both boundaries, SKM516 for a composition's segments.

    Precedence (SPEC.md section 11.1): a window that fails SKM506 is not checked further; a
    profile whose frame fails SKM515 is not compared with the arrays (SKM508)."""
    T = int(meta["trajectory"]["num_frames"])
    out: list[Finding] = []
    windows = {}
    for side in ("entry", "exit"):
        b = meta["boundary"][side]
        start, end = b["window"]
        field = f"boundary.{side}.window"
        if not 0 <= start < end <= T:
            out.append(Finding.make("SKM506", field, f"window [{start}, {end}) is empty or outside the clip's "
                                    f"{T} frames", [start, end]))
            continue
        windows[side] = (start, end)
        outside = [c for c in b["candidates"] if not start <= c < end]
        if outside:
            out.append(Finding.make("SKM507", f"boundary.{side}.candidates",
                                    f"candidate frames {outside[:5]} lie outside the window [{start}, {end})",
                                    outside[:20]))
        out += _profile_findings(side, b["profile"], start if side == "entry" else end - 1, arrays)
    if "entry" in windows and "exit" in windows and windows["exit"][1] <= windows["entry"][0]:
        out.append(Finding.make("SKM506", "boundary.exit.window", "exit window ends before the entry window starts",
                                [list(windows["entry"]), list(windows["exit"])]))
    feasibility = meta["boundary"]["exit"].get("feasibility")
    if isinstance(feasibility, dict):
        out += _feasibility_findings(feasibility, T)
    composition = meta["semantic"]["provenance"].get("composition")
    if isinstance(composition, dict):
        out += _segment_findings(composition["segments"], T)
    return out


def _profile_findings(side: str, profile: dict[str, Any], boundary_frame: int,
                      arrays: dict[str, np.ndarray]) -> list[Finding]:
    frame = profile["frame"]
    if frame != boundary_frame:
        which = "start" if side == "entry" else "end - 1"
        return [Finding.make("SKM515", f"boundary.{side}.profile.frame",
                             f"profile frame {frame} is not the {side} window's {which}, frame {boundary_frame}",
                             frame)]
    q = arrays.get("joint_pos")
    if q is None:
        return []
    stored = np.asarray(profile["joint_pos"], dtype=np.float64)
    if stored.shape != q[frame].shape or np.abs(stored - q[frame]).max() > BOUNDARY_PROFILE_TOLERANCE:
        return [Finding.make("SKM508", f"boundary.{side}.profile.joint_pos",
                             f"profile joint positions differ from joint_pos at frame {frame}")]
    return []


def _feasibility_findings(feasibility: dict[str, Any], T: int) -> list[Finding]:
    field = "boundary.exit.feasibility"
    checked = feasibility.get("checked_frames")
    latest = feasibility["latest_feasible_frame"]
    frames = ([] if checked is None else list(checked)) + ([] if latest is None else [latest])
    outside = [f for f in frames if not 0 <= f < T]
    if outside:
        return [Finding.make("SKM517", field, f"frames {outside[:5]} lie outside the clip's {T} frames", outside[:20])]
    if latest is not None and checked is not None and latest not in checked:
        return [Finding.make("SKM517", f"{field}.latest_feasible_frame",
                             f"latest_feasible_frame {latest} is not one of checked_frames {list(checked)[:10]}",
                             latest)]
    return []


def _segment_findings(segments: list[dict[str, Any]], T: int) -> list[Finding]:
    expected = 0
    for i, seg in enumerate(segments):
        start, end = seg["start_frame"], seg["end_frame"]
        if start != expected or end <= start:
            what = (f"starts at frame {start}, where the previous segment ended at {expected}" if start != expected
                    else f"is empty ([{start}, {end}))")
            return [Finding.make("SKM516", f"semantic.provenance.composition.segments[{i}]",
                                 f"segment {seg['name']!r} {what}", [start, end])]
        expected = end
    if expected != T:
        return [Finding.make("SKM516", "semantic.provenance.composition.segments",
                             f"the segments end at frame {expected}; the clip has {T} frames", expected)]
    return []
