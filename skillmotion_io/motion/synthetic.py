"""Generated G1 clips: the demo's fallback where no real data exists, and test fixtures.

They start from the profile's home pose, stand on both feet, and move only what the
skill needs, so they are valid assets by construction.
"""

from __future__ import annotations

import numpy as np

from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.model import Provenance, SkillAsset
from skillmotion_io.model.execution import utc_now
from skillmotion_io.motion.build import make_asset, make_trajectory
from skillmotion_io.version import LIBRARY_VERSION

SKILLS = ("wave", "squat", "walk_forward")


def generated_clip(skill: str = "wave", *, seconds: float = 4.0, fps: float = 30.0, seed: int = 0,
                   profile_name: str = "unitree_g1_29dof", dtype: str = "float64",
                   created: str | None = None, with_bodies: bool = False) -> SkillAsset:
    """A smooth ``skill`` clip; ``seed`` varies amplitude and phase slightly."""
    if skill not in SKILLS:
        raise ValueError(f"unknown generated skill {skill!r}; choose from {', '.join(SKILLS)}")
    profile = get_profile(profile_name)
    names = profile.joint_names
    idx = {n: i for i, n in enumerate(names)}
    rng = np.random.default_rng(seed)
    T = int(round(seconds * fps)) + 1
    t = np.arange(T) / fps
    q = np.tile(profile.default_pose, (T, 1))
    root = np.zeros((T, 3))
    root[:, 2] = profile.default_root_height or 0.78
    yaw = np.zeros(T)
    ramp = 0.5 - 0.5 * np.cos(np.pi * np.clip(t / 0.5, 0, 1)) * 1.0
    ramp = ramp * (0.5 - 0.5 * np.cos(np.pi * np.clip((t[-1] - t) / 0.5, 0, 1)))
    amp = 1.0 + 0.1 * rng.standard_normal()
    phase = 0.3 * rng.standard_normal()
    contacts = np.ones((T, 2))
    if skill == "wave":
        if "right_shoulder_roll_joint" in idx:
            q[:, idx["right_shoulder_roll_joint"]] += -1.1 * ramp * amp
            q[:, idx["right_elbow_joint"]] += -0.6 * ramp
            q[:, idx["right_shoulder_yaw_joint"]] += 0.5 * ramp * np.sin(2 * np.pi * 1.2 * t + phase)
    elif skill == "squat":
        depth = 0.5 * amp * (0.5 - 0.5 * np.cos(2 * np.pi * t / max(seconds, 1e-6)))
        q[:, idx["left_hip_pitch_joint"]] += -depth
        q[:, idx["right_hip_pitch_joint"]] += -depth
        q[:, idx["left_knee_joint"]] += 2 * depth
        q[:, idx["right_knee_joint"]] += 2 * depth
        q[:, idx["left_ankle_pitch_joint"]] += -np.minimum(depth, 0.6)
        q[:, idx["right_ankle_pitch_joint"]] += -np.minimum(depth, 0.6)
        root[:, 2] -= 0.32 * (1 - np.cos(depth))  # the pelvis lowers as the knees bend
    else:  # walk_forward: a gait-like leg swing with the root advancing at 0.4 m/s
        speed = 0.4 * amp
        gait = np.sin(2 * np.pi * 1.0 * t + phase) * ramp
        q[:, idx["left_hip_pitch_joint"]] += -0.35 * gait
        q[:, idx["right_hip_pitch_joint"]] += 0.35 * gait
        q[:, idx["left_knee_joint"]] += 0.4 * np.maximum(gait, 0)
        q[:, idx["right_knee_joint"]] += 0.4 * np.maximum(-gait, 0)
        root[:, 0] = np.cumsum(np.full(T, speed / fps) * ramp) - speed / fps * ramp[0]
        contacts[:, 0] = (gait <= 0.2).astype(float)
        contacts[:, 1] = (gait >= -0.2).astype(float)
    q = np.clip(q, profile.lower, profile.upper)
    quat = np.stack([np.cos(yaw / 2), np.zeros(T), np.zeros(T), np.sin(yaw / 2)], axis=-1)
    body_names = body_pos = body_quat = None
    if with_bodies:  # a coarse stand-in for FK: pelvis and feet only, for format coverage
        body_names = ("pelvis", "left_ankle_roll_link", "right_ankle_roll_link")
        body_pos = np.stack([root, root + [0.0, 0.12, -0.75], root + [0.0, -0.12, -0.75]], axis=1)
        body_quat = np.repeat(quat[:, None, :], 3, axis=1)
    traj = make_trajectory(fps=fps, joint_names=names, joint_pos=q, root_pos=root, root_quat_wxyz=quat,
                           contacts=contacts, contact_confidence=np.ones((T, 2)), body_names=body_names,
                           body_pos=body_pos, body_quat_wxyz=body_quat, dtype=dtype)
    prov = Provenance(source_kind="synthetic", converter="skillmotion.synthetic", converter_version=LIBRARY_VERSION,
                      dataset="generated", licence="CC0-1.0", created=created or utc_now(),
                      details={"skill": skill, "seed": seed, "seconds": seconds})
    label = skill.replace("_", " ")
    return make_asset(asset_id=f"generated/{skill}-{seed}", trajectory=traj, label=label, provenance=prov,
                      aliases=(skill,) if label != skill else (), embodiment=profile_name)
