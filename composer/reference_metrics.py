"""Reference-level metrics of a composed reference, before anything is executed.

Per transition: the largest adjacent joint-position jump across it (frame before to
frame after; the measured 99th percentile inside untouched clips was 0.157 rad per
0.033 s frame), mean joint jerk inside it, and foot skating (the fastest a foot on the
floor slides) inside it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from skillmotion_io.model import SkillAsset

TRANSITION_KINDS = ("seam", "bridge", "blend")


def _jerk(q: np.ndarray, fps: float) -> float:
    return float(np.mean(np.abs(np.diff(q, 3, axis=0))) * fps**3) if q.shape[0] >= 4 else 0.0


def reference_metrics(asset: SkillAsset, *, skating: bool = True) -> dict[str, Any]:
    comp = asset.semantic.provenance.composition
    traj = asset.trajectory
    q = np.asarray(traj.joint_pos, dtype=np.float64)
    fps = traj.fps
    steps = np.abs(np.diff(q, axis=0)).max(axis=1)  # steps[k]: jump from frame k to k+1
    foot_speed = foot_on_floor = None
    if skating:
        from skillmotion_io.kinematics import kinematics_for
        from skillmotion_io.motion.ground import foot_speeds

        fk = kinematics_for(asset.execution.embodiment).collision_fk(traj)
        foot_speed, foot_on_floor = foot_speeds(fk, fps), fk.foot_low_z < 0.01
    transitions = []
    segments = list(comp.segments) if comp else []
    for i, seg in enumerate(segments):
        if seg.kind in TRANSITION_KINDS:
            lo, hi = max(seg.start_frame - 1, 0), min(seg.end_frame, len(steps))  # jumps into, inside, out of it
        elif i > 0 and segments[i - 1].kind == "skill":
            lo, hi = seg.start_frame - 1, seg.start_frame  # a direct switch: the one jump between the skills
        else:
            continue
        row: dict[str, Any] = {"segment": seg.name, "kind": seg.kind if seg.kind != "skill" else "direct",
                               "start_frame": seg.start_frame,
                               "dq_max": float(steps[lo:hi].max()) if hi > lo else 0.0,
                               "jerk_mean": _jerk(q[max(lo - 1, 0):hi + 2], fps)}
        if foot_speed is not None and foot_on_floor is not None:
            window = slice(lo, hi + 1)
            sliding = np.where(foot_on_floor[window], foot_speed[window], 0.0)
            row["skate_max_mps"] = float(sliding.max()) if sliding.size else 0.0
        transitions.append(row)
    dq = [t["dq_max"] for t in transitions]
    return {"frames": traj.num_frames, "duration_s": round(traj.duration_s, 3), "transitions": transitions,
            "dq_seam_mean": float(np.mean(dq)) if dq else 0.0, "dq_seam_max": float(np.max(dq)) if dq else 0.0,
            "dq_clip_p99": float(np.percentile(steps, 99)) if steps.size else 0.0,
            "jerk_mean": _jerk(q, fps)}
