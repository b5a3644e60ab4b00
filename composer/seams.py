"""Seam operators: the quintic (C2) seam of the CHOREO paper's Eqs. 4-6, the cubic Hermite baseline, and the
decaying offset of an inertialization blend.

A quintic per coordinate matches position, velocity and acceleration at both ends:
x(t) = c0 + c1 t + ... + c5 t^5 with six coefficients from the two end states.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

LN2 = float(np.log(2.0))


def quintic_coefficients(x0: ArrayLike, v0: ArrayLike, a0: ArrayLike, x1: ArrayLike, v1: ArrayLike,
                         a1: ArrayLike, T: float) -> np.ndarray:
    """(6, D) coefficients of the quintic from (x0, v0, a0) at t = 0 to (x1, v1, a1) at t = T."""
    x0, v0, a0, x1, v1, a1 = (np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in (x0, v0, a0, x1, v1, a1))
    dx = x1 - x0
    c3 = (20 * dx - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T**2) / (2 * T**3)
    c4 = (-30 * dx + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T**2) / (2 * T**4)
    c5 = (12 * dx - 6 * (v1 + v0) * T - (a0 - a1) * T**2) / (2 * T**5)
    return np.stack([x0, v0, a0 / 2, c3, c4, c5])


def evaluate(coeffs: np.ndarray, t: np.ndarray, derivative: int = 0) -> np.ndarray:
    """(len(t), D) values (or a derivative) of polynomials with (K, D) coefficients, lowest order first."""
    t = np.asarray(t, dtype=np.float64)
    k = np.arange(coeffs.shape[0])
    out = np.zeros((t.shape[0], coeffs.shape[1]))
    for i in k[derivative:]:
        factor = np.prod(np.arange(i - derivative + 1, i + 1)) if derivative else 1
        out += factor * np.power.outer(t, i - derivative)[:, None] * coeffs[i][None, :]
    return out


def quintic_seam(x0: ArrayLike, v0: ArrayLike, a0: ArrayLike, x1: ArrayLike, v1: ArrayLike, a1: ArrayLike,
                 T: float, fps: float) -> np.ndarray:
    """The seam's interior frames (strictly between the two end frames, which stay where they are)."""
    n = max(int(round(T * fps)), 1)
    times = np.arange(1, n) / fps
    return evaluate(quintic_coefficients(x0, v0, a0, x1, v1, a1, n / fps), times)


def hermite_seam(x0: np.ndarray, v0: np.ndarray, x1: np.ndarray, v1: np.ndarray, T: float, fps: float) -> np.ndarray:
    """Cubic Hermite interior frames (C1: positions and velocities match, accelerations do not)."""
    n = max(int(round(T * fps)), 1)
    T = n / fps
    s = (np.arange(1, n) / n)[:, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * x0 + h10 * T * v0 + h01 * x1 + h11 * T * v1


def seam_duration(dq_max: float, dh: float, dxy: float, *, min_s: float, max_s: float, joint_speed: float,
                  height_speed: float, planar_speed: float) -> float:
    """Long enough that the quintic's peak speed (1.875 x gap / T) stays under each bound."""
    return float(seam_durations(np.array(dq_max), np.array(dh), np.array(dxy), min_s=min_s, max_s=max_s,
                                joint_speed=joint_speed, height_speed=height_speed, planar_speed=planar_speed))


def quintic_seams(x0: np.ndarray, v0: np.ndarray, a0: np.ndarray, x1: np.ndarray, v1: np.ndarray, a1: np.ndarray,
                  n: int, fps: float) -> np.ndarray:
    """Interior frames (P, n - 1, D) of P quintic seams of ``n`` frame intervals each, at once.

    The same operator as ``quintic_seam`` (its inputs stacked to (P, D)): the hot path of
    checking hundreds of candidate transitions in one go.
    """
    T = n / fps
    c = quintic_coefficients(x0.ravel(), v0.ravel(), a0.ravel(), x1.ravel(), v1.ravel(), a1.ravel(), T)  # (6, P*D)
    t = np.arange(1, n) / fps
    powers = np.power.outer(t, np.arange(6))  # (n - 1, 6)
    return (powers @ c).reshape(len(t), *x0.shape).transpose(1, 0, 2)


def seam_durations(dq_max: np.ndarray, dh: np.ndarray, dxy: np.ndarray, *, min_s: float, max_s: float,
                   joint_speed: float, height_speed: float, planar_speed: float) -> np.ndarray:
    """``seam_duration`` for many gaps at once."""
    need = np.maximum.reduce([1.875 * dq_max / joint_speed, 1.875 * np.abs(dh) / height_speed,
                              1.875 * np.abs(dxy) / planar_speed, np.full(np.shape(dq_max), min_s)])
    return np.minimum(need, max_s)


def spring_offset(x0: np.ndarray, v0: np.ndarray, half_life_s: float, t: np.ndarray) -> np.ndarray:
    """(len(t), D) offset of a critically damped spring from (x0, v0) at times ``t``: position and velocity
    continuous at t = 0, decaying with ``half_life_s`` (exact, as in dead blending and inertialization)."""
    y = 2.0 * LN2 / half_life_s
    j1 = v0 + y * x0
    return np.exp(-y * t)[:, None] * (x0[None] + j1[None] * t[:, None])
