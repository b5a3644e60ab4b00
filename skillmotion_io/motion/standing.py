"""The standing pose and the quintic blend into it.

Shared by the runner's exit check (does the robot survive leaving this skill into
standing?) and the composer's standing bridges, so that both mean the same stand.
"""

from __future__ import annotations

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.model import SkillAsset, Trajectory
from skillmotion_io.motion.build import rebuild_trajectory

STANDING_HEIGHT_FALLBACK_M = 0.79


def quintic(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk blend 10s^3 - 15s^4 + 6s^5: zero velocity and acceleration at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def standing_joint_pos(profile: str, joint_names: tuple[str, ...]) -> np.ndarray:
    """The profile's home pose in ``joint_names`` order."""
    prof = get_profile(profile)
    home = {j.name: j.default for j in prof.joints}
    return np.array([home.get(n, 0.0) for n in joint_names])


def append_exit_to_standing(traj: Trajectory, profile: str, *, transition_s: float = 0.5,
                            stand_s: float = 1.5, from_frame: int | None = None) -> tuple[Trajectory, int]:
    """``traj`` up to ``from_frame`` (default: its last), then a quintic blend into standing, then standing.

    The stand keeps the exit's planar position and heading, levels roll and pitch and
    puts the root at the profile's standing height. Returns the trajectory and the
    first frame of the transition.
    """
    end = traj.num_frames - 1 if from_frame is None else int(from_frame)
    fps = traj.fps
    q = np.asarray(traj.joint_pos, dtype=np.float64)[:end + 1]
    pos = np.asarray(traj.root_pos, dtype=np.float64)[:end + 1]
    quat = traj.root_quat_wxyz()[:end + 1]
    n_blend = max(int(round(transition_s * fps)), 1)
    n_stand = max(int(round(stand_s * fps)), 0)
    s = quintic(np.arange(1, n_blend + n_stand + 1) / n_blend)[:, None]
    q_stand = standing_joint_pos(profile, traj.joint_names)
    height = get_profile(profile).default_root_height or STANDING_HEIGHT_FALLBACK_M
    stand_pos = np.array([pos[-1, 0], pos[-1, 1], height])
    stand_quat = rotations.yaw_quat(float(rotations.yaw(quat[-1])))
    new_q = (1 - s) * q[-1] + s * q_stand
    new_pos = (1 - s) * pos[-1] + s * stand_pos
    new_quat = rotations.slerp(np.broadcast_to(quat[-1], (len(s), 4)), np.broadcast_to(stand_quat, (len(s), 4)),
                               s[:, 0])
    contacts = np.concatenate([np.asarray(traj.contacts)[:end + 1], np.ones((len(s), 2))])
    confidence = np.concatenate([np.asarray(traj.contact_confidence)[:end + 1], np.full((len(s), 2), 0.5)])
    out = rebuild_trajectory(traj, joint_pos=np.concatenate([q, new_q]), root_pos=np.concatenate([pos, new_pos]),
                             root_quat_wxyz=np.concatenate([quat, new_quat]), contacts=contacts,
                             contact_confidence=confidence, body_names=None, body_pos=None, body_quat_wxyz=None)
    return out, end + 1


STANDING_ID = "skillmotion/stand"
STANDING_LABEL = "stand"  # the label the composer finds its bridge asset by (BridgeConfig.stand_label)
STANDING_CONVERTER = "skillmotion.standing"  # the provenance converter of every asset make_standing_asset builds


def make_standing_asset(profile: str = "unitree_g1_29dof", *, seconds: float = 3.0, fps: float = 30.0,
                        asset_id: str = STANDING_ID, level: bool = True) -> SkillAsset:
    """A standing pose held for ``seconds``: the bridge asset the composer inserts between skills
    too different to seam directly. Built from the profile's home pose, levelled onto the floor
    with forward kinematics, and (by the caller) admitted like any other asset."""
    from skillmotion_io.model import Provenance
    from skillmotion_io.model.execution import utc_now
    from skillmotion_io.motion.build import make_asset, make_trajectory

    prof = get_profile(profile)
    n = max(int(round(seconds * fps)) + 1, 2)
    q = np.tile(standing_joint_pos(profile, prof.joint_names), (n, 1))
    pos = np.tile([0.0, 0.0, prof.default_root_height or STANDING_HEIGHT_FALLBACK_M], (n, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    traj = make_trajectory(fps=fps, joint_names=prof.joint_names, joint_pos=q, root_pos=pos, root_quat_wxyz=quat)
    facts: dict = {}
    if level:
        from skillmotion_io.kinematics import kinematics_for
        from skillmotion_io.motion.normalize import level_and_contacts

        traj, facts = level_and_contacts(traj, kinematics_for(profile))
    prov = Provenance(source_kind="synthetic", converter=STANDING_CONVERTER, converter_version="0.1.0",
                      created=utc_now(), details={"pose": "profile home pose", **facts})
    return make_asset(asset_id=asset_id, trajectory=traj, label=STANDING_LABEL, aliases=("standing", "idle", "stand still"),
                      provenance=prov, embodiment=profile)
