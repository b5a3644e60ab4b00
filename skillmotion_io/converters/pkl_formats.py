"""Pickle formats: PHC/ASAP (joblib, several clips per file) and GMR-style (plain pickle)."""

from __future__ import annotations

import abc
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from skillmotion_io.converters.base import (
    ConvertedClip,
    SignedFormatConverter,
    check_finite,
    check_frames,
    conversion_error,
    joint_names_for_dof,
    pickle_signature,
    quat_norm_deviation,
    require_keys,
    source_rate,
    unit_quaternions,
)
from skillmotion_io.converters.safe_pickle import load_joblib, load_pickle
from skillmotion_io.rotations import to_wxyz

PHC_KEYS = ("root_trans_offset", "root_rot", "dof")
GMR_KEYS = ("fps", "root_pos", "root_rot", "dof_pos")


def _try(loader: Any, path: Path) -> Any:
    try:
        return loader(path)
    except Exception:
        return None


def _read_pickle(loader: Any, path: Path) -> Any:
    try:
        return loader(path)
    except (pickle.UnpicklingError, EOFError, ValueError, KeyError, OSError, IndexError) as exc:
        detail = str(exc) or ("the data ends early (truncated)" if isinstance(exc, EOFError) else "no detail")
        raise conversion_error(path, f"unreadable pickle: {type(exc).__name__}: {detail}") from exc


def _xyzw_clip(path: Path, motion: dict, *, joints: str, root_pos: str, root_rot: str, fps: float,
               name: str | None = None, facts: dict | None = None) -> ConvertedClip:
    """A clip from a dict holding joint positions, a root position and an x,y,z,w root quaternion."""
    q = np.asarray(motion[joints], dtype=np.float64)
    pos = np.asarray(motion[root_pos], dtype=np.float64)
    quat = np.asarray(motion[root_rot], dtype=np.float64)
    check_frames(path, q.shape[0], **{root_pos: pos, root_rot: quat})
    check_finite(path, **{joints: q, root_pos: pos, root_rot: quat})
    return ConvertedClip(source_path=path, fps=float(fps), joint_names=joint_names_for_dof(path, q.shape[1]),
                         joint_pos=q, root_pos=pos,
                         root_quat_wxyz=unit_quaternions(path, to_wxyz(quat, "xyzw"), root_rot), name=name,
                         facts={"quaternion_order": "xyzw", "root_quat_norm_deviation": quat_norm_deviation(quat),
                                **(facts or {})})


class PklConverter(SignedFormatConverter):
    """A pickle format: ``.pkl``, or a binary pickle's leading bytes; a subclass names its ``loader`` (one of
    :mod:`.safe_pickle`'s) and says what the document it loads holds (:meth:`holds`)."""

    suffixes = (".pkl",)
    signature = staticmethod(pickle_signature)
    loader: staticmethod[[Path], Any]

    def sniff_content(self, path: Path) -> bool:
        return self.holds(_try(self.loader, path))

    @abc.abstractmethod
    def holds(self, data: Any) -> bool:
        """Whether ``data``, the loaded document (None when it did not load), is in this format."""

    def load(self, path: Path) -> Any:
        """The loaded document; a pickle that does not load is a ConversionError naming why."""
        return _read_pickle(self.loader, path)


class PhcPklConverter(PklConverter):
    """``{clip_name: {root_trans_offset, root_rot (x,y,z,w), dof (T,23), fps}}`` through joblib."""

    format_id = "phc-pkl"
    priority = 60
    description = "PHC/ASAP joblib PKL ({clip: {root_trans_offset, root_rot x,y,z,w, dof, fps}}), 23 or 29 DoF"
    loader = staticmethod(load_joblib)

    def holds(self, data: Any) -> bool:
        return isinstance(data, dict) and bool(data) and all(
            isinstance(v, dict) and all(k in v for k in PHC_KEYS) for v in data.values())

    def read(self, path: Path, *, fps: float | None = None) -> list[ConvertedClip]:
        data = self.load(path)
        if not isinstance(data, dict) or not data:
            raise conversion_error(path, "expected {clip_name: motion} in a joblib pickle")
        clips = []
        for name, motion in data.items():
            require_keys(path, motion, PHC_KEYS)
            rate = source_rate(path, motion.get("fps"), fps)
            if not rate:
                raise conversion_error(path, f"clip {name!r} stores no fps: pass --fps", field="fps")
            clips.append(_xyzw_clip(path, motion, joints="dof", root_pos="root_trans_offset", root_rot="root_rot",
                                    fps=rate, name=str(name), facts={"clip": str(name)}))
        return clips


class GmrPklConverter(PklConverter):
    """``{fps (float), root_pos, root_rot (x,y,z,w), dof_pos (T,23|29), local_body_pos, link_body_list}``."""

    format_id = "gmr-pkl"
    priority = 70
    description = "GMR-style PKL (fps often non-integer, root_pos, root_rot x,y,z,w, dof_pos), 23 or 29 DoF"
    loader = staticmethod(load_pickle)

    def holds(self, data: Any) -> bool:
        return isinstance(data, dict) and all(k in data for k in GMR_KEYS)

    def read(self, path: Path, *, fps: float | None = None) -> list[ConvertedClip]:
        data = self.load(path)
        if not isinstance(data, dict):
            raise conversion_error(path, "expected a dict of arrays")
        require_keys(path, data, GMR_KEYS)
        rate = source_rate(path, data["fps"], fps)
        if rate is None or not np.isfinite(rate) or rate <= 0:
            raise conversion_error(path, f"fps {rate} is not a positive rate", field="fps")
        return [_xyzw_clip(path, data, joints="dof_pos", root_pos="root_pos", root_rot="root_rot", fps=rate,
                           facts={"source_fps_exact": float(data["fps"])})]
