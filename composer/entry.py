"""Where an asset may be entered: frames where the robot is supported.

State-conditioned entry that only minimises d will happily enter a get-up clip
mid-fall or a jump in flight, when the pose there happens to match. A tracker handed
such a frame starts the skill in a state it cannot hold. A frame is supported when a
foot is in contact (where contacts are known) and the root and joints move at
moderate speeds; unknown contacts (confidence 0) are judged by the speeds alone
(``skillmotion_io.motion.motion_state.supported``).
"""

from __future__ import annotations

import numpy as np

from skillmotion_composer.clip import Clip
from skillmotion_composer.config import EntryConfig
from skillmotion_io.motion.motion_state import supported


def _thresholds(cfg: EntryConfig) -> dict[str, float]:
    return {"contact": cfg.contact, "max_vertical_speed": cfg.max_vertical_speed,
            "max_root_speed": cfg.max_root_speed, "max_joint_speed": cfg.max_joint_speed}


def supported_frames(clip: Clip, cfg: EntryConfig) -> np.ndarray:
    """(n,) bool: the frames of ``clip`` where the robot is supported (reads its frames)."""
    key = ("supported", cfg)
    cached = clip.cache.get(key)
    if cached is not None:
        return cached
    f = clip.features
    vertical, root_speed, joint_speed = f.support_speeds()
    out = supported(f.contacts, f.confidence, vertical, root_speed, joint_speed, **_thresholds(cfg))
    clip.cache[key] = out
    return out


def supported_entries(clip: Clip, cfg: EntryConfig) -> np.ndarray:
    """(k,) bool: whether the robot is supported at each entry candidate, from the clip's boundary profile."""
    key = ("supported_entries", cfg)
    cached = clip.cache.get(key)
    if cached is None:
        p = clip.profile
        cached = clip.cache[key] = supported(p.contacts, p.confidence, p.vertical, p.root_speed, p.joint_speed,
                                             **_thresholds(cfg))
    return cached


def supported_entries_of(clips: list[Clip], cfg: EntryConfig) -> None:
    """:func:`supported_entries` of many clips in one vectorised pass (cached on each)."""
    key = ("supported_entries", cfg)
    todo = list({id(c): c for c in clips if key not in c.cache}.values())
    if not todo:
        return
    profiles = [c.profile for c in todo]
    contacts, confidence, vertical, root_speed, joint_speed = (
        np.concatenate([getattr(p, f) for p in profiles])
        for f in ("contacts", "confidence", "vertical", "root_speed", "joint_speed"))
    ok = supported(contacts, confidence, vertical, root_speed, joint_speed, **_thresholds(cfg))
    for c, part in zip(todo, np.split(ok, np.cumsum([len(p.frames) for p in profiles])[:-1])):
        c.cache[key] = part


def supported_entry(clip: Clip, frame: int, cfg: EntryConfig) -> bool:
    """Whether the robot is supported at ``frame``: from the profile at an entry candidate, else the frames."""
    k = clip.profile.row(frame)
    return bool(supported_frames(clip, cfg)[frame] if k is None else supported_entries(clip, cfg)[k])
