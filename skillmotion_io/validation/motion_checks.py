"""Layer 6 (motion, optional): is the motion physically plausible for its body?

Needs the embodiment's MuJoCo model (forward kinematics), so it runs only when asked
(``skillmotion validate --motion``) and always in the admission gate. Thresholds
were chosen against the 135 public G1 clips of six datasets (g1_moves, ProtoMotions
Kimodo, TWIST2, GMT, ASAP, holosoma) after ground levelling: every admitted clip
stays below them, the known glitches exceed them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.core.findings import Finding
from skillmotion_io.kinematics import RobotKinematics
from skillmotion_io.motion.ground import foot_speeds

PENETRATION_LIMIT_M = 0.05  # any collision geometry deeper than this below z = 0
SKATE_HEIGHT_M = 0.01  # the supporting (lower) foot this close to the floor ...
SKATE_SPEED_MPS = 0.5  # ... sliding faster than this ...
SKATE_MIN_S = 0.4  # ... for longer than a swing phase is skating (shorter: a swing foot brushing the floor)
SKATE_SUPPORT_SPEED_MPS = 0.15  # unless the other foot is also on the floor and this still (it bears the weight)
JOINT_ACC_LIMIT = 1000.0  # rad/s^2, second differences at the clip's rate
ROOT_ACC_LIMIT = 100.0  # m/s^2 (about 10 g)


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    """Length and start of the longest run of True."""
    best, start, run = 0, 0, 0
    for i, v in enumerate(mask):
        run = run + 1 if v else 0
        if run > best:
            best, start = run, i - run + 1
    return best, start


def check_motion(meta: dict[str, Any], arrays: dict[str, np.ndarray], kinematics: RobotKinematics) -> list[Finding]:
    traj_meta = meta["trajectory"]
    fps = float(traj_meta["fps"])
    names = tuple(traj_meta["joint_names"])
    quat = rotations.to_wxyz(np.asarray(arrays["root_quat"], dtype=np.float64), traj_meta["quaternion_order"])
    q = np.asarray(arrays["joint_pos"], dtype=np.float64)
    root = np.asarray(arrays["root_pos"], dtype=np.float64)
    fk = kinematics.collision_fk_qpos(kinematics.qpos(names, q, root, quat))
    findings: list[Finding] = []

    depth = -np.minimum(fk.foot_low_z.min(axis=1), fk.other_low_z)
    worst = int(np.argmax(depth))
    if depth[worst] > PENETRATION_LIMIT_M:
        on_foot = fk.foot_low_z[worst].min() <= fk.other_low_z[worst]
        geom = "a foot" if on_foot else fk.geom_names[int(fk.other_low_geom[worst])]
        findings.append(Finding.make(
            "SKM509", "trajectory.root_pos",
            f"{geom} is {depth[worst]:.3f} m below the floor at frame {worst} (limit {PENETRATION_LIMIT_M} m)",
            {"depth_m": float(depth[worst]), "frame": worst, "geom": geom,
             "frames_over_limit": int((depth > PENETRATION_LIMIT_M).sum())}))

    speed = foot_speeds(fk, fps)
    on_floor = fk.foot_low_z < SKATE_HEIGHT_M
    for side, body in enumerate(("left", "right")):
        # a foot brushing the floor while the other one stands still is a swing, not a skate
        other_supports = on_floor[:, 1 - side] & (speed[:, 1 - side] < SKATE_SUPPORT_SPEED_MPS)
        sliding = on_floor[:, side] & ~other_supports & (speed[:, side] > SKATE_SPEED_MPS)
        run, start = _longest_run(sliding)
        if run / fps >= SKATE_MIN_S:
            findings.append(Finding.make(
                "SKM510", "trajectory.joint_pos",
                f"{body} foot slides along the floor for {run / fps:.2f} s from frame {start} "
                f"(faster than {SKATE_SPEED_MPS} m/s within {SKATE_HEIGHT_M} m of the floor)",
                {"foot": body, "duration_s": run / fps, "start_frame": start,
                 "mean_speed_mps": float(speed[start:start + run, side].mean())}))

    if q.shape[0] >= 3:
        acc = np.abs(np.diff(q, 2, axis=0)) * fps * fps
        frame, joint = np.unravel_index(int(np.argmax(acc)), acc.shape)
        if acc[frame, joint] > JOINT_ACC_LIMIT:
            findings.append(Finding.make(
                "SKM511", "trajectory.joint_pos",
                f"joint {names[joint]} accelerates at {acc[frame, joint]:.0f} rad/s^2 at frame {frame + 1} "
                f"(limit {JOINT_ACC_LIMIT:.0f})",
                {"joint": names[joint], "frame": int(frame + 1), "acc": float(acc[frame, joint]),
                 "frames_over_limit": int((acc > JOINT_ACC_LIMIT).any(axis=1).sum())}))
        racc = np.linalg.norm(np.diff(root, 2, axis=0), axis=1) * fps * fps
        rframe = int(np.argmax(racc))
        if racc[rframe] > ROOT_ACC_LIMIT:
            findings.append(Finding.make(
                "SKM511", "trajectory.root_pos",
                f"root accelerates at {racc[rframe]:.1f} m/s^2 at frame {rframe + 1} (limit {ROOT_ACC_LIMIT:.0f})",
                {"frame": rframe + 1, "acc": float(racc[rframe])}))
    return findings
