import numpy as np
import pytest

from skillmotion_io import rotations as R


def test_order_round_trip():
    q = R.quat_normalize(np.random.default_rng(0).normal(size=(10, 4)))
    assert np.array_equal(R.to_wxyz(R.from_wxyz(q, "xyzw"), "xyzw"), q)
    assert np.array_equal(R.from_wxyz(q, "xyzw")[:, 3], q[:, 0])
    with pytest.raises(ValueError):
        R.to_wxyz(q, "zyxw")


def test_rotate_matches_yaw():
    q = R.yaw_quat(np.pi / 2)
    assert np.allclose(R.quat_rotate(q, np.array([1.0, 0, 0])), [0, 1, 0])
    assert np.isclose(R.yaw(q), np.pi / 2)
    assert np.allclose(R.quat_rotate_inverse(q, R.quat_rotate(q, np.array([0.3, -2, 1]))), [0.3, -2, 1])


def test_angular_velocity_of_constant_rate_is_exact():
    fps, rate = 30.0, 1.3
    t = np.arange(60) / fps
    q = R.yaw_quat(rate * t)
    w = R.angular_velocity_world(q, 1 / fps)
    assert np.allclose(w[:, 2], rate)
    assert np.allclose(w[:, :2], 0)


def test_slerp_endpoints_midpoint_and_short_path():
    a, b = R.yaw_quat(0.0), R.yaw_quat(1.0)
    assert np.allclose(R.slerp(a, b, 0.0), a)
    assert np.allclose(R.slerp(a, b, 1.0), b)
    assert np.isclose(R.yaw(R.slerp(a, b, 0.5)), 0.5)
    assert np.isclose(R.yaw(R.slerp(a, -b, 0.5)), 0.5)  # -b is the same rotation: take the short way
