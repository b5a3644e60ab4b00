"""A thin wrapper over one ``rr.RecordingStream`` that remembers what it wrote.

Why: the CLI's ``--json`` reports how many entities a recording holds, and every view module
logs whole trajectories through ``send_columns``. Routing both through one object keeps the
columnar rule in one place (``scalars`` and ``send`` take whole columns, never one frame) and
counts entities without reading the file back.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr

TIME = "time"  # duration timeline, seconds: shared by assets and runs, so --compare lines up
FRAME = "frame"  # sequence timeline of an asset's frames
STEP = "step"  # sequence timeline of a run's control steps


def part(name: str) -> str:
    """One escaped entity-path part (joint and body names are safe today; asset ids have '/')."""
    return rr.escape_entity_path_part(name)


class Recorder:
    """Logs under an optional prefix (``a/``, ``b/`` in a comparison) and tracks entity paths.

    In a comparison each side has a ``label`` (prepended to series names, so the legends of
    overlaid plots say which is which) and may have an ``accent`` colour for the series that
    identify it (joint q, root height, tracking error): see ``accent_or``.
    """

    def __init__(self, stream: rr.RecordingStream, prefix: str = "", *, label: str = "",
                 accent: Sequence[int] | None = None) -> None:
        self.stream = stream
        self.prefix = prefix.strip("/")
        self.label = label
        self.accent = None if accent is None else tuple(accent)
        self.entities: set[str] = set()

    def child(self, prefix: str, *, accent: Sequence[int] | None = None) -> Recorder:
        """A recorder writing under ``prefix`` into the same stream, sharing the entity set."""
        rec = Recorder(self.stream, f"{self.prefix}/{prefix}" if self.prefix else prefix, label=prefix,
                       accent=accent)
        rec.entities = self.entities
        return rec

    def accent_or(self, color: Sequence[int]) -> Sequence[int]:
        return self.accent or color

    def path(self, entity: str) -> str:
        entity = entity.strip("/")
        full = f"{self.prefix}/{entity}" if self.prefix and entity else (self.prefix or entity)
        return "/" + full

    def log(self, entity: str, *archetypes: Any, static: bool = False) -> None:
        path = self.path(entity)
        self.entities.add(path)
        self.stream.log(path, *archetypes, static=static)

    def send(self, entity: str, index: Sequence[rr.TimeColumn], columns: Any) -> None:
        path = self.path(entity)
        self.entities.add(path)
        self.stream.send_columns(path, indexes=list(index), columns=columns)

    def scalars(self, entity: str, index: Sequence[rr.TimeColumn], values: np.ndarray, *,
                color: Sequence[int] | None = None, name: str | None = None, width: float | None = None,
                points: bool = False) -> None:
        """A whole series in one call, with its static style (name, colour) logged once."""
        style: Any
        if name and self.label:
            name = f"{self.label}: {name}"
        if points:
            style = rr.SeriesPoints(colors=[color] if color else None, names=[name] if name else None,
                                    marker_sizes=[4.0])
        else:
            style = rr.SeriesLines(colors=[color] if color else None, names=[name] if name else None,
                                   widths=[width] if width else None)
        self.log(entity, style, static=True)
        self.send(entity, index, rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))


@dataclass(frozen=True)
class Logged:
    """What a view module wrote: enough for the blueprint, the screenshot and ``--json``."""

    kind: str  # asset | composed | run
    name: str
    frames: int
    times: np.ndarray  # (N,) seconds of each row on the ``time`` timeline
    index_timeline: str  # frame | step
    joint_names: tuple[str, ...]
    root_xy: np.ndarray  # (N, 2) the root over the floor per row: where a screenshot's camera looks
    segment_kinds: tuple[str, ...] = ()


def to_ns(seconds: np.ndarray | float) -> np.ndarray:
    """Seconds to whole nanoseconds, rounded: Rerun truncates float seconds, which puts frame 2 of a
    30 Hz clip (0.0666... s) on 66666666 ns, a nanosecond before where rounding puts it."""
    return np.round(np.asarray(seconds, dtype=np.float64) * 1e9).astype("timedelta64[ns]")


def time_index(times: np.ndarray, sequence_name: str, sequence: np.ndarray) -> list[rr.TimeColumn]:
    """The two timelines every trajectory is logged on: seconds and its own counter."""
    return [rr.TimeColumn(TIME, duration=to_ns(times)),
            rr.TimeColumn(sequence_name, sequence=np.asarray(sequence, dtype=np.int64))]
