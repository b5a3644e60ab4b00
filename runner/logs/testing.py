"""Reading a Rerun recording back, for tests: entity paths, row counts, columns, scalars, transforms.

These use ``rerun.chunk.RrdReader``: rerun-sdk 0.41 has no ``rerun.dataframe`` module any
more, and its DataFusion reader needs the optional ``datafusion`` package, whereas raw chunks
are plain pyarrow. They stream the file chunk by chunk, so they also read a file cut short by
a killed run (no footer). Entity paths are Rerun's canonical form, with a leading ``/``.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from rerun.chunk import Chunk, RrdReader


def _chunks(path: Path | str) -> Iterator[Chunk]:
    yield from RrdReader(path).stream()


def _entity(path: str) -> str:
    return path if path.startswith("/") else "/" + path


def rrd_entity_paths(path: Path | str) -> set[str]:
    """Every entity with data in the recording (``/robot/pelvis``, ...), properties excluded."""
    return {c.entity_path for c in _chunks(path) if not c.entity_path.startswith("/__properties")}


def rrd_row_counts(path: Path | str, index: str = "step") -> dict[str, int]:
    """Distinct values of timeline ``index`` per entity: rows actually logged over time."""
    seen: dict[str, set[int]] = defaultdict(set)
    for c in _chunks(path):
        if index in c.timeline_names:
            seen[c.entity_path].update(c.to_record_batch().column(index).cast(pa.int64()).to_pylist())
    return {k: len(v) for k, v in seen.items()}


def rrd_column(path: Path | str, entity: str, component: str,
               index: str = "step") -> tuple[np.ndarray, list[Any]]:
    """(index values, per-row values) of one component, e.g. ``"TextLog:text"``, in index order.

    Each value is the row's list of instances (one for everything this logger writes). ``index``
    ``"time"`` gives int64 nanoseconds.
    """
    entity = _entity(entity)
    ids: list[int] = []
    values: list[Any] = []
    for c in _chunks(path):
        if c.entity_path != entity or index not in c.timeline_names:
            continue
        batch = c.to_record_batch()
        if component not in batch.schema.names:
            continue
        ids += batch.column(index).cast(pa.int64()).to_pylist()
        values += batch.column(component).to_pylist()
    order = np.argsort(np.asarray(ids, dtype=np.int64), kind="stable")
    return np.asarray(ids, dtype=np.int64)[order], [values[i] for i in order]


def rrd_static(path: Path | str, entity: str, component: str) -> Any:
    """The last static value of a component (e.g. ``"TextDocument:text"``), None if never logged."""
    entity = _entity(entity)
    value = None
    for c in _chunks(path):
        if c.entity_path == entity and c.is_static:
            batch = c.to_record_batch()
            if component in batch.schema.names and batch.num_rows:
                value = batch.column(component).to_pylist()[-1]
    return value[0] if isinstance(value, list) and len(value) == 1 else value


def rrd_scalars(path: Path | str, entity: str, index: str = "step") -> tuple[np.ndarray, np.ndarray]:
    """(index values, scalars) of a ``Scalars`` entity, sorted by the index."""
    ids, values = rrd_column(path, entity, "Scalars:scalars", index)
    return ids, np.array([v[0] if v else np.nan for v in values], dtype=np.float64)


def rrd_transforms(path: Path | str, entity: str,
                   index: str = "step") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(index values, (N, 3) translations, (N, 4) x,y,z,w quaternions) of a ``Transform3D`` entity."""
    ids, trans = rrd_column(path, entity, "Transform3D:translation", index)
    ids_q, quats = rrd_column(path, entity, "Transform3D:quaternion", index)
    if not np.array_equal(ids, ids_q):
        raise ValueError(f"{entity}: translation and quaternion rows differ")
    t = np.array([v[0] for v in trans], dtype=np.float64).reshape(-1, 3)
    q = np.array([v[0] for v in quats], dtype=np.float64).reshape(-1, 4)
    return ids, t, q


def rrd_component_rows(path: Path | str, component: str) -> dict[str, int]:
    """Rows (static and temporal) that carry ``component`` (e.g. ``"Mesh3D:vertex_positions"``), per entity.

    What a recording holds of a kind of data: a mesh logged twice is two rows, wherever it is.
    """
    rows: dict[str, int] = defaultdict(int)
    for c in _chunks(path):
        batch = c.to_record_batch()
        if component in batch.schema.names:
            rows[c.entity_path] += sum(v is not None for v in batch.column(component).to_pylist())
    return dict(rows)


def rrd_has_blueprint(path: Path | str) -> bool:
    """Whether the file carries a blueprint store (the layout the viewer opens with)."""
    return bool(RrdReader(path).blueprints())


__all__ = ["rrd_column", "rrd_component_rows", "rrd_entity_paths", "rrd_has_blueprint", "rrd_row_counts", "rrd_scalars", "rrd_static",
           "rrd_transforms"]
