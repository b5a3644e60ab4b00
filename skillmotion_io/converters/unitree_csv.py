"""Unitree / LAFAN1-style CSV: no header, root x,y,z, root quaternion x,y,z,w, joints.

36 columns for the 29-DoF G1, 30 for the 23-DoF variant. The file stores no rate:
it comes from ``fps`` or a sidecar (``<name>.json`` with ``{"fps": ...}``, or a
g1_moves ``manifest.json`` two levels up).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skillmotion_io.converters.base import (
    ConvertedClip,
    SourceConverter,
    conversion_error,
    manifest_clip,
    quat_norm_deviation,
    source_rate,
    unit_quaternions,
)
from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.rotations import to_wxyz

COLUMNS_TO_PROFILE = {36: "unitree_g1_29dof", 30: "unitree_g1_23dof"}


def numpy_text_error(exc: Exception) -> str:
    """NumPy's text-parsing error without its advice on ``usecols`` (which means nothing to a user)."""
    return str(exc).split("; use `usecols`")[0]


def read_sidecar(path: Path) -> dict | None:
    """The sidecar ``NAME.json`` beside ``NAME.csv`` (``{"fps": N}``, and the label and aliases that
    ``skillmotion export`` writes there), or None when there is none or it is not such a document."""
    side = path.with_suffix(".json")
    if not side.is_file():
        return None
    try:
        doc = json.loads(side.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and "fps" in doc else None


def sidecar_fps(path: Path, side: dict | None) -> float | None:
    """The rate from ``side`` (the file's sidecar, read once by the caller), else from a dataset manifest."""
    if side is not None:
        fps = side.get("fps")
        return float(fps) if isinstance(fps, int | float) and fps > 0 else None
    clip = manifest_clip(path)
    return float(clip["fps"]) if clip and clip.get("fps") else None


class UnitreeCsvConverter(SourceConverter):
    format_id = "unitree-csv"
    priority = 10
    description = "Unitree/LAFAN1 CSV (root xyz, quaternion x,y,z,w, 29 or 23 joints; fps from --fps or a sidecar)"
    quaternion_order = "xyzw"
    default_fps: float | None = None
    suffixes = (".csv",)

    def is_companion(self, path: Path) -> bool:
        return path.suffix.lower() == ".json" and path.with_suffix(".csv").is_file() \
            and read_sidecar(path.with_suffix(".csv")) is not None

    def sniff(self, path: Path) -> bool:
        if path.suffix.lower() not in self.suffixes:
            return False
        with open(path, errors="replace") as fh:
            first = fh.readline()
        return len(first.split(",")) in COLUMNS_TO_PROFILE

    def read(self, path: Path, *, fps: float | None = None) -> list[ConvertedClip]:
        if path.stat().st_size == 0:
            raise conversion_error(path, "empty file: 0 frames; a clip needs at least 2")
        try:
            data = np.loadtxt(path, delimiter=",", ndmin=2)
        except (ValueError, OSError) as exc:
            raise conversion_error(path, f"not a numeric CSV: {numpy_text_error(exc)}") from exc
        if data.shape[0] < 2:
            raise conversion_error(path, f"{data.shape[0]} frames; a clip needs at least 2")
        profile_name = COLUMNS_TO_PROFILE.get(data.shape[1])
        if profile_name is None:
            raise conversion_error(path, f"{data.shape[1]} columns; expected 36 (29-DoF) or 30 (23-DoF)",
                                   field="columns")
        if not np.isfinite(data).all():
            bad = int(np.argwhere(~np.isfinite(data))[0][0])
            raise conversion_error(path, f"non-finite values, first in frame {bad}", field=f"row {bad}")
        side = read_sidecar(path)
        rate = source_rate(path, sidecar_fps(path, side), fps) or self.default_fps
        if rate is None or rate <= 0:
            raise conversion_error(path, "the file stores no frame rate: pass --fps or add a sidecar", field="fps")
        quat = unit_quaternions(path, to_wxyz(data[:, 3:7], self.quaternion_order), "root_quat")
        label = (side or {}).get("label")
        label = label if isinstance(label, str) and label else None
        aliases = tuple(a for a in (side or {}).get("aliases") or () if isinstance(a, str)) if label else ()
        return [ConvertedClip(label=label, aliases=aliases, source_path=path, fps=float(rate),
                              joint_names=get_profile(profile_name).joint_names,
                              joint_pos=data[:, 7:], root_pos=data[:, :3], root_quat_wxyz=quat,
                              facts={"source_profile": profile_name, "quaternion_order": self.quaternion_order,
                                     "root_quat_norm_deviation": quat_norm_deviation(data[:, 3:7])})]
