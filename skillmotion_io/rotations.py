"""Quaternion helpers (vectorised over leading axes). Internal order is always w,x,y,z."""

from __future__ import annotations

import numpy as np

QUATERNION_ORDERS = ("wxyz", "xyzw")


def to_wxyz(q: np.ndarray, order: str) -> np.ndarray:
    """Reorder ``q`` from ``order`` into w,x,y,z (a view-free copy)."""
    if order == "wxyz":
        return np.array(q, copy=True)
    if order == "xyzw":
        return np.concatenate([q[..., 3:4], q[..., 0:3]], axis=-1)
    raise ValueError(f"unknown quaternion order {order!r}; expected one of {QUATERNION_ORDERS}")


def from_wxyz(q: np.ndarray, order: str) -> np.ndarray:
    if order == "wxyz":
        return np.array(q, copy=True)
    if order == "xyzw":
        return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)
    raise ValueError(f"unknown quaternion order {order!r}; expected one of {QUATERNION_ORDERS}")


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (...,3) by unit quaternions ``q`` (...,4)."""
    if isinstance(q, np.ndarray) and isinstance(v, np.ndarray) and q.shape == (4,) and v.shape == (3,) \
            and q.dtype == v.dtype == np.float64:
        return _quat_rotate_one(q, v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _quat_rotate_one(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``quat_rotate`` of one vector by one quaternion in Python floats: the same products and sums in
    the same order (so the same doubles) without numpy's per-call overhead, which made the trackers'
    observations cost more than their policies."""
    w, x, y, z = q.tolist()
    v0, v1, v2 = v.tolist()
    t0, t1, t2 = 2.0 * (y * v2 - z * v1), 2.0 * (z * v0 - x * v2), 2.0 * (x * v1 - y * v0)
    return np.array([v0 + w * t0 + (y * t2 - z * t1), v1 + w * t1 + (z * t0 - x * t2),
                     v2 + w * t2 + (x * t1 - y * t0)])


def quat_rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return quat_rotate(quat_conj(q), v)


def yaw(q: np.ndarray) -> np.ndarray:
    """Heading angle (rotation about world z) of w,x,y,z quaternions."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_quat(angle: np.ndarray | float) -> np.ndarray:
    a = np.asarray(angle, dtype=np.float64) * 0.5
    zeros = np.zeros_like(a)
    return np.stack([np.cos(a), zeros, zeros, np.sin(a)], axis=-1)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Axis-angle vectors of unit quaternions, taking the short way round."""
    q = np.where(q[..., :1] < 0, -q, q)
    vec = q[..., 1:]
    s = np.linalg.norm(vec, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-12), 2.0)
    return vec * scale


def angular_velocity_world(q: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocity of a w,x,y,z sequence by central differences.

    Uses the relative rotation q[t+1]·q[t-1]* (one-sided at the ends), so it is exact
    for constant rates and never differentiates quaternion components directly.
    """
    n = q.shape[0]
    omega = np.zeros(q.shape[:-1] + (3,))
    if n < 2:
        return omega
    nxt = np.concatenate([q[1:], q[-1:]], axis=0)
    prv = np.concatenate([q[:1], q[:-1]], axis=0)
    span = np.full(n, 2.0 * dt)
    span[0] = span[-1] = dt
    rel = quat_mul(nxt, quat_conj(prv))
    return quat_to_rotvec(rel) / span.reshape((n,) + (1,) * (q.ndim - 1))


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation between unit quaternions, elementwise in ``t`` in [0, 1]."""
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    small = sin_theta < 1e-9
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / np.where(small, 1.0, sin_theta))
    w1 = np.where(small, t, np.sin(t * theta) / np.where(small, 1.0, sin_theta))
    return quat_normalize(w0 * q0 + w1 * q1)
