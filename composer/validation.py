"""Hard gates on constructed seams and bridges: joint limits, velocity limits, acceleration bound.

A seam that asks for more than the robot can do is rejected and the next candidate
tried; the reason is recorded in the boundary's decision.
"""

from __future__ import annotations

import numpy as np

from composer.config import ValidationBounds
from skillmotion_io.profiles import EmbodimentProfile


def check_frames(q: np.ndarray, fps: float, profile: EmbodimentProfile, joint_names: tuple[str, ...],
                 bounds: ValidationBounds) -> list[str]:
    """Violations in a run of frames ``q`` (the seam with one kept frame on each side)."""
    index = {j.name: j for j in profile.joints}
    joints = [index[n] for n in joint_names]
    lower = np.array([j.lower for j in joints]) - bounds.limit_tolerance
    upper = np.array([j.upper for j in joints]) + bounds.limit_tolerance
    problems = []
    over = (q < lower) | (q > upper)
    if over.any():
        j = int(np.argmax(over.any(axis=0)))
        problems.append(f"joint limit: {joint_names[j]} reaches {q[:, j][over[:, j]][0]:.3f} rad")
    if q.shape[0] >= 2:
        vel = np.abs(np.diff(q, axis=0)) * fps
        limits = np.array([j.velocity_limit or np.inf for j in joints])
        if (vel > limits).any():
            j = int(np.argmax((vel / limits).max(axis=0)))
            problems.append(f"velocity limit: {joint_names[j]} at {vel[:, j].max():.1f} rad/s")
    if q.shape[0] >= 3:
        acc = np.abs(np.diff(q, 2, axis=0)) * fps * fps
        if acc.max() > bounds.joint_acc:
            j = int(np.argmax(acc.max(axis=0)))
            problems.append(f"acceleration: {joint_names[j]} at {acc[:, j].max():.0f} rad/s^2")
    return problems
