"""The converter interface and its registry."""

from __future__ import annotations

import abc
import hashlib
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np

from skillmotion_io.errors import ConversionError, UsageError

ENTRY_POINT_GROUP = "skillmotion.converters"


@dataclass(frozen=True, kw_only=True, eq=False)
class ConvertedClip:
    """A source clip read into canonical conventions, before resampling and assembly.

    Quaternions are w,x,y,z; joint positions follow ``joint_names``; ``fps`` is the
    source's own rate (any positive float).
    """

    source_path: Path
    fps: float
    joint_names: tuple[str, ...]
    joint_pos: np.ndarray
    root_pos: np.ndarray
    root_quat_wxyz: np.ndarray
    facts: dict[str, object] = field(default_factory=dict)


class SourceConverter(abc.ABC):
    """Reads one source format. Subclasses set ``format_id`` and ``description``."""

    format_id: str
    description: str
    version: str = "0.1.0"

    @abc.abstractmethod
    def sniff(self, path: Path) -> bool:
        """Cheap content check: could ``path`` be in this format?"""

    @abc.abstractmethod
    def read(self, path: Path, *, fps: float | None = None) -> list[ConvertedClip]:
        """Read the clips of ``path`` (a file may hold several); raise ConversionError."""


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def available_converters() -> dict[str, type[SourceConverter]]:
    """Converters registered under the entry-point group, by format id."""
    out: dict[str, type[SourceConverter]] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            cls = ep.load()
        except Exception:  # a broken plug-in must not take the built-ins down with it
            continue
        out[ep.name] = cls
    if "unitree-csv" not in out:  # running from a source tree without an install
        from skillmotion_io.converters.unitree_csv import UnitreeCsvConverter

        out["unitree-csv"] = UnitreeCsvConverter
    return out


def get_converter(format_id: str) -> SourceConverter:
    converters = available_converters()
    if format_id not in converters:
        raise UsageError(f"unknown format {format_id!r}; known: {', '.join(sorted(converters))}", field="--format")
    return converters[format_id]()


def conversion_error(path: Path, message: str, field: str | None = None) -> ConversionError:
    return ConversionError(message, path=path, field=field)
