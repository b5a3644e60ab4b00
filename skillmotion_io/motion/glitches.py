"""Edge glitches: frames at a clip's start or end that teleport the root or snap a joint.

Retargeted clips often begin or end with a frame from another pose (twist2 walks start
with 0.25-0.8 rad one-frame joint jumps or 1.2-5 m root jumps; an asap clip ends with
a 0.24 m root jump). A jump is judged against the steps right after it (or before it,
at the end), not against the whole clip: fast clips have interior steps larger than
some of these glitches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROOT_JUMP_M = 0.1
JOINT_JUMP_MIN_RAD = 0.15
JOINT_JUMP_FACTOR = 5.0
EDGE_FRAMES = 10  # how far into the clip a glitch may sit
CONTEXT = 3  # steps of context compared with a candidate jump


@dataclass(frozen=True)
class Trim:
    start: int  # first frame kept
    stop: int  # one past the last frame kept
    reasons: tuple[str, ...]

    @property
    def trimmed(self) -> bool:
        return bool(self.reasons)


def _is_glitch(i: int, dq: np.ndarray, dr: np.ndarray, context: np.ndarray) -> str | None:
    if dr[i] > ROOT_JUMP_M:
        return f"root jumps {dr[i]:.3f} m in one frame"
    ref = float(context.max()) if context.size else 0.0
    if dq[i] > max(JOINT_JUMP_MIN_RAD, JOINT_JUMP_FACTOR * ref):
        return f"a joint jumps {dq[i]:.3f} rad in one frame (next steps at most {ref:.3f} rad)"
    return None


def find_edge_glitches(joint_pos: np.ndarray, root_pos: np.ndarray) -> Trim:
    """The frame range to keep; never trims more than ``EDGE_FRAMES`` frames at either end."""
    n = joint_pos.shape[0]
    if n < 2 * (EDGE_FRAMES + CONTEXT) + 2:
        return Trim(0, n, ())
    dq = np.abs(np.diff(joint_pos, axis=0)).max(axis=1)  # step i: frame i -> i + 1
    dr = np.linalg.norm(np.diff(root_pos, axis=0), axis=1)
    start, stop, reasons = 0, n, []
    for i in range(EDGE_FRAMES):
        why = _is_glitch(i, dq, dr, dq[i + 1:i + 1 + CONTEXT])
        if why:
            start, reason = i + 1, f"frames 0-{i}: {why} at frame {i}"
    if start:
        reasons.append(reason)
    for i in range(n - 2, n - 2 - EDGE_FRAMES, -1):
        why = _is_glitch(i, dq, dr, dq[max(i - CONTEXT, 0):i])
        if why:
            stop, reason = i + 1, f"frames {i + 1}-{n - 1}: {why} at frame {i + 1}"
    if stop < n:
        reasons.append(reason)
    return Trim(start, stop, tuple(reasons))
