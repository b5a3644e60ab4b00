"""Format detection by content, with the reason it gives."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from skillmotion_io.converters.base import SourceConverter
from skillmotion_io.converters.registry import available_converters, get_converter
from skillmotion_io.converters.unitree_csv import numpy_text_error
from skillmotion_io.core.errors import ConversionError, SkillMotionError
from skillmotion_io.rotations import quat_rotate, to_wxyz

CSV_FORMATS = {"unitree-csv": "xyzw", "kimodo-csv": "wxyz"}


@dataclass(frozen=True)
class Detection:
    format_id: str | None
    reason: str
    # with no format_id: the formats the file's name or leading bytes claim (a damaged file of
    # one of them, not an unknown file)
    claimed: tuple[str, ...] = ()


HEAD_BYTES = 512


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
    converters = available_converters()
    matches = []
    for format_id, cls in converters.items():
        try:
            if cls().sniff(path):
                matches.append(format_id)
        except Exception:  # a sniff that chokes on a file simply does not claim it
            continue
    if set(matches) & set(CSV_FORMATS):
        try:
            detection = _csv_order(path)
        except ValueError as exc:
            detection = Detection(None, f"not a numeric CSV: {numpy_text_error(exc)}")
        if detection.format_id is None:
            claimed = claimed_formats(path, converters) or tuple(m for m in matches if m in CSV_FORMATS)
            return replace(detection, claimed=claimed)
        return detection
    if not matches:
        return Detection(None, "no known format matches the content", claimed=claimed_formats(path, converters))
    return Detection(matches[0], f"content matches {matches[0]}")


def claimed_formats(path: Path, converters: dict[str, type[SourceConverter]] | None = None) -> tuple[str, ...]:
    """The formats whose file-name suffix or leading bytes ``path`` carries, in detection order."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(HEAD_BYTES)
    except OSError:
        head = b""
    out = []
    for format_id, cls in (converters or available_converters()).items():
        try:
            claims = getattr(cls(), "claims", None)
            if claims is not None and claims(path, head):
                out.append(format_id)
        except Exception:  # a plug-in's broken claim claims nothing
            continue
    return tuple(out)


def damaged_file_error(path: Path, detection: Detection, fps: float | None = None) -> SkillMotionError:
    """Why a file claimed by ``detection.claimed`` does not convert, in each claiming parser's words.

    Every claiming converter reads the file; identical reasons are given once. A converter
    that reads it although detection refused it (a CSV whose root is upside down, a pickle
    not named ``.pkl``) contributes detection's reason.
    """
    reasons: dict[str, list[str]] = {}
    codes: list[str] = []
    field = None
    for format_id in detection.claimed:
        try:
            get_converter(format_id).read(path, fps=fps)
        except SkillMotionError as exc:
            reason = exc.message
            codes.append(exc.code)
            field = field or exc.field
        except Exception as exc:  # a reader bug still names the file and the reader
            reason = f"unexpected {type(exc).__name__}: {exc}"
        else:
            reason = f"{detection.reason} (pass --format {format_id} to read it so)"
        reasons.setdefault(reason, []).append(format_id)
    if len(reasons) == 1:
        detail = next(iter(reasons))
    else:
        detail = "; ".join(f"{' and '.join(ids)}: {reason}" for reason, ids in reasons.items())
    formats = " or ".join(detection.claimed)
    return ConversionError(f"damaged {formats} file (claimed by its name or leading bytes): {detail}",
                           code=codes[0] if codes else ConversionError.code, path=path, field=field)
