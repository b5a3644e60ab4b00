"""Segmentation: long clips (g1_moves dances run 30-130 s) become skill-sized assets.

Cuts fall at natural low-velocity frames: within each [min, max] duration window
after the previous cut, the frame where the smoothed mean joint speed is lowest.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.model import SkillAsset
from skillmotion_io.motion.build import make_asset, make_trajectory
from skillmotion_io.motion.framing import start_at_origin

DEFAULT_MIN_S = 3.0
DEFAULT_MAX_S = 8.0


def cut_frames(joint_vel: np.ndarray, fps: float, min_s: float, max_s: float) -> list[int]:
    """Segment boundaries [0, c1, ..., T] with every piece between min_s and max_s long where possible."""
    T = joint_vel.shape[0]
    lo, hi = int(round(min_s * fps)), int(round(max_s * fps))
    speed = np.mean(np.abs(joint_vel), axis=1)
    k = max(1, int(round(0.2 * fps)))
    smooth = np.convolve(speed, np.ones(k) / k, mode="same")
    cuts = [0]
    while T - cuts[-1] > hi:
        start = cuts[-1]
        window = smooth[start + lo:min(start + hi, T - lo) + 1]
        if window.size == 0:
            break
        cuts.append(start + lo + int(np.argmin(window)))
    cuts.append(T)
    return cuts


def segment(asset: SkillAsset, *, min_s: float = DEFAULT_MIN_S, max_s: float = DEFAULT_MAX_S) -> list[SkillAsset]:
    """The asset itself when short enough, else its segments, each starting at the origin facing +x."""
    traj = asset.trajectory
    if traj.duration_s <= max_s:
        return [asset]
    cuts = cut_frames(np.asarray(traj.joint_vel), traj.fps, min_s, max_s)
    prov = asset.semantic.provenance
    base = prov.source_frame_range[0] if prov.source_frame_range else 0
    ratio = (prov.source_fps or traj.fps) / traj.fps
    out = []
    for n, (a, b) in enumerate(zip(cuts[:-1], cuts[1:])):
        b_incl = min(b + 1, traj.num_frames)  # adjacent segments share their cut frame
        has_bodies = traj.body_pos is not None and traj.body_quat is not None
        framed = start_at_origin(
            traj.root_pos[a:b_incl], traj.root_quat_wxyz()[a:b_incl],
            traj.body_pos[a:b_incl] if has_bodies else None,  # type: ignore[index]
            rotations.to_wxyz(np.asarray(traj.body_quat[a:b_incl]), traj.quaternion_order)  # type: ignore[index]
            if has_bodies else None)
        piece = make_trajectory(fps=traj.fps, joint_names=traj.joint_names, joint_pos=traj.joint_pos[a:b_incl],
                                root_pos=framed.root_pos, root_quat_wxyz=framed.root_quat_wxyz,
                                contacts=traj.contacts[a:b_incl], contact_confidence=traj.contact_confidence[a:b_incl],
                                dtype=traj.dtype, body_names=traj.body_names if has_bodies else None,
                                body_pos=framed.body_pos, body_quat_wxyz=framed.body_quat_wxyz)
        seg_prov = replace(prov, parents=(asset.id,),
                           source_frame_range=(base + int(round(a * ratio)), base + int(round((b_incl - 1) * ratio)) + 1),
                           details={**prov.details, "segment": n, "segment_frames_in_parent": [a, b_incl]})
        out.append(make_asset(asset_id=f"{asset.id}#{n:02d}", trajectory=piece, label=asset.label,
                              aliases=asset.semantic.aliases, provenance=seg_prov,
                              embodiment=asset.execution.embodiment, locked_joints=asset.execution.locked_joints))
    return out
