"""Gates on constructed seams and bridges, relative to their endpoints: what a transition *adds*.

A transition may not go further past a joint, velocity or acceleration bound than its
own endpoints already are. Real clips sit at their limits (an ankle at its roll stop,
a fast kick): judging a seam between such endpoints by the absolute bounds rejects
every candidate, although the seam asks nothing the clips did not. So each bound is
widened, per joint, to what the two kept endpoint frames already reach, and the excess
beyond that is measured. Many candidates are checked at once (``check_batch``): the
hot path of state-conditioned matching builds hundreds of seams per boundary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillmotion_composer.config import ValidationBounds
from skillmotion_io.embodiment_profiles import EmbodimentProfile

# scales that put the three kinds of excess on one footing for "least violating" ranking
POSITION_SCALE = 0.1  # rad
VELOCITY_SCALE = 1.0  # fraction of the joint's (widened) velocity limit
ACCELERATION_SCALE = 1.0  # fraction of the (widened) acceleration bound


@dataclass(frozen=True)
class JointBounds:
    """The embodiment's bounds in the order of a trajectory's joints."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    names: tuple[str, ...]

    @classmethod
    def of(cls, profile: EmbodimentProfile, joint_names: tuple[str, ...]) -> JointBounds:
        index = {j.name: j for j in profile.joints}
        joints = [index[n] for n in joint_names]
        return cls(lower=np.array([j.lower for j in joints]), upper=np.array([j.upper for j in joints]),
                   velocity=np.array([j.velocity_limit or np.inf for j in joints]), names=tuple(joint_names))


@dataclass(frozen=True)
class TransitionCheck:
    """What a transition adds beyond its endpoints: a violation score (0: passes) and the reasons."""

    excess: float
    problems: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.problems


def check_batch(q: np.ndarray, qd_ends: np.ndarray, qdd_ends: np.ndarray, fps: float, bounds: JointBounds,
                limits: ValidationBounds) -> list[TransitionCheck]:
    """Check P transitions at once.

    ``q`` (P, F, J): each transition's frames, the kept endpoint frames included (first and
    last); ``qd_ends``/``qdd_ends`` (P, 2, J): the endpoints' own velocities and accelerations.
    """
    lower, upper = widened_limits(bounds, q[:, [0, -1], :], limits.limit_tolerance)
    pos_ex = np.maximum(np.maximum(q - upper[:, None], lower[:, None] - q), 0.0).max(axis=1)  # (P, J)
    vel_lim = np.maximum(bounds.velocity[None], np.abs(qd_ends).max(axis=1))
    vel = np.abs(np.diff(q, axis=1)).max(axis=1) * fps if q.shape[1] >= 2 else np.zeros_like(pos_ex)
    vel_ex = np.maximum(vel - vel_lim, 0.0) / vel_lim
    acc_lim = np.maximum(limits.joint_acc, np.abs(qdd_ends).max(axis=1))
    acc = np.abs(np.diff(q, 2, axis=1)).max(axis=1) * fps * fps if q.shape[1] >= 3 else np.zeros_like(pos_ex)
    acc_ex = np.maximum(acc - acc_lim, 0.0) / acc_lim
    score = (pos_ex.max(axis=1) / POSITION_SCALE + vel_ex.max(axis=1) / VELOCITY_SCALE
             + acc_ex.max(axis=1) / ACCELERATION_SCALE)
    out = []
    for p in range(q.shape[0]):
        if score[p] <= 0.0:
            out.append(TransitionCheck(0.0, ()))
            continue
        problems = []
        if pos_ex[p].max() > 0:
            j = int(np.argmax(pos_ex[p]))
            problems.append(f"joint limit: {bounds.names[j]} {pos_ex[p, j]:.3f} rad further past its limit "
                            "than its endpoints")
        if vel_ex[p].max() > 0:
            j = int(np.argmax(vel_ex[p]))
            problems.append(f"velocity limit: {bounds.names[j]} at {vel[p, j]:.1f} rad/s "
                            f"(allowed {vel_lim[p, j]:.1f})")
        if acc_ex[p].max() > 0:
            j = int(np.argmax(acc_ex[p]))
            problems.append(f"acceleration: {bounds.names[j]} at {acc[p, j]:.0f} rad/s^2 "
                            f"(allowed {acc_lim[p, j]:.0f})")
        out.append(TransitionCheck(float(score[p]), tuple(problems)))
    return out


def check_frames(q: np.ndarray, fps: float, bounds: JointBounds, limits: ValidationBounds,
                 qd_ends: np.ndarray | None = None, qdd_ends: np.ndarray | None = None) -> TransitionCheck:
    """One transition's frames ``q`` (F, J), endpoints included."""
    zeros = np.zeros((1, 2, q.shape[1]))
    return check_batch(q[None], zeros if qd_ends is None else qd_ends[None],
                       zeros if qdd_ends is None else qdd_ends[None], fps, bounds, limits)[0]


def widened_limits(bounds: JointBounds, ends: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) per transition: the joint limits widened to the endpoints (``ends`` (P, 2, J))."""
    return (np.minimum(bounds.lower[None], ends.min(axis=1)) - tolerance,
            np.maximum(bounds.upper[None], ends.max(axis=1)) + tolerance)


def bend_into_limits(inner: np.ndarray, ends: np.ndarray, bounds: JointBounds, knee: float) -> np.ndarray:
    """Seam interiors (P, F, J) kept inside the joint limits widened to their endpoints ``ends`` (P, 2, J)."""
    lower, upper = widened_limits(bounds, ends, 0.0)
    return saturate(inner, ends, lower, upper, knee)


def saturate(q: np.ndarray, ends: np.ndarray, lower: np.ndarray, upper: np.ndarray, knee: float) -> np.ndarray:
    """Seam frames ``q`` (P, F, J) kept inside [lower, upper] (P, J) smoothly.

    Only a joint whose seam would overshoot is touched: above the higher of its endpoints
    (or ``knee`` below the bound, whichever is higher) it bends towards the bound along a
    tanh, so the quintic approaches the joint stop without a kink and without moving the
    endpoints ``ends`` (P, 2, J).
    """
    hi_start = np.maximum(upper - knee, ends.max(axis=1))
    lo_start = np.minimum(lower + knee, ends.min(axis=1))
    k_hi = np.maximum(upper - hi_start, 1e-9)[:, None]
    k_lo = np.maximum(lo_start - lower, 1e-9)[:, None]
    hs, ls = hi_start[:, None], lo_start[:, None]
    over = (q > upper[:, None]).any(axis=1, keepdims=True)
    under = (q < lower[:, None]).any(axis=1, keepdims=True)
    out = np.where(over & (q > hs), hs + k_hi * np.tanh((q - hs) / k_hi), q)
    out = np.where(under & (out < ls), ls - k_lo * np.tanh((ls - out) / k_lo), out)
    return np.clip(out, lower[:, None], upper[:, None])  # where the knee collapsed onto an endpoint at the stop
