"""Hand edits of a format-0.3 library's index, as a damaged or old writer would leave it (tests only).

``edit_index`` commits one new snapshot whose record and rows ``edit`` changed: the latest
commit record (a dict) and the live index rows (dicts of ``table.SCHEMA``), written as a
checkpoint and a record of the next generation, exactly as a writer commits.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import orjson

from skillmotion_io.library import snapshot
from skillmotion_io.library.table import rows_table, write_parquet


def latest_record_path(path: Path) -> Path:
    return sorted((path / snapshot.LOG_DIR).glob("*.json"))[-1]


def edit_index(path: Path, edit: Callable[[dict[str, Any], list[dict[str, Any]]], None]) -> None:
    record = snapshot.latest_record(path)
    table, removed = snapshot.read_snapshot_rows(path, record)
    rows = table.to_pylist()
    doc = orjson.loads(latest_record_path(path).read_bytes())
    edit(doc, rows)
    generation = record.generation + 1
    base = snapshot.new_name(snapshot.CHECKPOINT_DIR, generation)
    write_parquet(rows_table(rows), path / base)
    doc.update(generation=generation, base=base, chunks=[])
    (path / snapshot.record_name(generation)).write_bytes(orjson.dumps(doc))


def strip_profiles(doc: dict[str, Any], rows: list[dict[str, Any]]) -> None:
    """A writer from before boundary profiles: no profile records, no profile arrays named."""
    for part in doc["partitions"].values():
        part.pop("profiles", None)
    for row in rows:
        row.update(profile_offset=None, profile_count=None, profile_content_sha256=None, profile_sha256=None)
