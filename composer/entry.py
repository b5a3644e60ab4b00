"""Where an asset may be entered: frames where the robot is supported.

State-conditioned entry that only minimises d will happily enter a get-up clip
mid-fall or a jump in flight, when the pose there happens to match. A tracker handed
such a frame starts the skill in a state it cannot hold. A frame is supported when a
foot is in contact (where contacts are known) and the root and joints move at
moderate speeds; unknown contacts (confidence 0) are judged by the speeds alone.
"""

from __future__ import annotations

import numpy as np

from composer.clip import Clip
from composer.config import EntryConfig


def supported_frames(clip: Clip, cfg: EntryConfig) -> np.ndarray:
    """(n,) bool: the frames of ``clip`` where the robot is supported."""
    key = ("supported", cfg)
    cached = clip.cache.get(key)
    if cached is not None:
        return cached
    known = clip.confidence > 0
    foot = ((clip.contacts >= cfg.contact) & known).any(axis=1) | ~known.any(axis=1)
    calm = ((np.abs(clip.vel[:, 2]) <= cfg.max_vertical_speed)
            & (np.linalg.norm(clip.vel, axis=1) <= cfg.max_root_speed)
            & (np.abs(clip.qd).mean(axis=1) <= cfg.max_joint_speed))
    out = foot & calm
    clip.cache[key] = out
    return out
