"""Resampling to a target rate: joints linearly, root orientation by slerp.

Source and target times are computed from frame indices and rates directly
(t = i / fps), so non-integer source rates such as 29.87 Hz are handled exactly.
"""

from __future__ import annotations

import numpy as np

from skillmotion_io.rotations import slerp


def target_times(num_frames: int, source_fps: float, target_fps: float) -> np.ndarray:
    duration = (num_frames - 1) / source_fps
    count = int(np.floor(duration * target_fps + 1e-9)) + 1
    return np.arange(count) / target_fps


def _bracket(times: np.ndarray, source_fps: float, num_frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    s = times * source_fps
    i0 = np.clip(np.floor(s + 1e-9).astype(int), 0, num_frames - 1)
    i1 = np.clip(i0 + 1, 0, num_frames - 1)
    w = np.clip(s - i0, 0.0, 1.0)
    return i0, i1, w


def resample_linear(values: np.ndarray, source_fps: float, times: np.ndarray) -> np.ndarray:
    i0, i1, w = _bracket(times, source_fps, values.shape[0])
    w = w.reshape((-1,) + (1,) * (values.ndim - 1))
    return values[i0] * (1.0 - w) + values[i1] * w


def resample_quat(quat_wxyz: np.ndarray, source_fps: float, times: np.ndarray) -> np.ndarray:
    i0, i1, w = _bracket(times, source_fps, quat_wxyz.shape[0])
    return slerp(quat_wxyz[i0], quat_wxyz[i1], w.reshape((-1,) + (1,) * (quat_wxyz.ndim - 2)))
