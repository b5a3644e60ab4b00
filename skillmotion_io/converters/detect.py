"""Format detection by content, with the reason it gives."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skillmotion_io.converters.base import available_converters
from skillmotion_io.rotations import quat_rotate, to_wxyz

CSV_FORMATS = {"unitree-csv": "xyzw", "kimodo-csv": "wxyz"}


@dataclass(frozen=True)
class Detection:
    format_id: str | None
    reason: str


def upright_fraction(quat: np.ndarray, order: str) -> float:
    """Fraction of frames whose pelvis z axis points up when ``quat`` is read in ``order``."""
    q = to_wxyz(quat, order)
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), 1e-12)
    up = quat_rotate(q, np.broadcast_to([0.0, 0.0, 1.0], q[..., :3].shape))
    return float(np.mean(up[:, 2] > 0.5))


def _csv_order(path: Path) -> Detection:
    data = np.loadtxt(path, delimiter=",", ndmin=2, max_rows=2000)
    scores = {fmt: upright_fraction(data[:, 3:7], order) for fmt, order in CSV_FORMATS.items()}
    best = max(scores, key=lambda k: scores[k])
    other = min(scores, key=lambda k: scores[k])
    if scores[best] < 0.5:
        return Detection(None, "neither quaternion order (x,y,z,w or w,x,y,z) keeps the pelvis upright "
                               f"({scores[best]:.0%} at best): the root looks upside down")
    return Detection(best, f"quaternion order {','.join(CSV_FORMATS[best])} keeps the pelvis upright in "
                           f"{scores[best]:.0%} of frames ({','.join(CSV_FORMATS[other])}: {scores[other]:.0%})")


def detect_format(path: Path) -> Detection:
    matches = []
    for format_id, cls in available_converters().items():
        try:
            if cls().sniff(path):
                matches.append(format_id)
        except Exception:  # a sniff that chokes on a file simply does not claim it
            continue
    if not matches:
        return Detection(None, "no known format matches the content")
    if set(matches) & set(CSV_FORMATS):
        try:
            return _csv_order(path)
        except ValueError as exc:
            return Detection(None, f"not a numeric CSV: {exc}")
    return Detection(matches[0], f"content matches {matches[0]}")
