"""The columnar index rows of a format-0.3 library: one Parquet row per asset (SPEC.md section 8.3).

A row holds what listings and composers read without an asset's whole metadata: id, label and
aliases, dataset, source kind, status, embodiment, frames, rate, checksums, partition and rows,
a per-tracker evidence summary, the boundary-profile record and the entry candidates. The full
metadata document is stored once per asset in a metadata file (``meta/<name>.parquet``, one
JSON string per row) and read on demand; its embodiment-level fields (joint and body names,
units, frames of reference) are stored once per partition (:mod:`skillmotion_io.library.embodiment`).

A row with ``removed`` true is a removal record (a tombstone). The live index is, for each id,
its row of the highest ``generation``, unless that row is a tombstone: the same rule any Parquet
reader applies with a window over ``id`` (docs/library.md).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import orjson
import pyarrow as pa
import pyarrow.parquet as pq

from skillmotion_io.atomic import atomic_file

SCHEMA = pa.schema([
    ("id", pa.string()), ("generation", pa.int64()), ("removed", pa.bool_()),
    ("label", pa.string()), ("aliases", pa.list_(pa.string())), ("dataset", pa.string()),
    ("source_kind", pa.string()), ("status", pa.string()), ("embodiment", pa.string()),
    ("motion_type", pa.string()), ("duration_s", pa.float64()), ("num_frames", pa.int64()), ("fps", pa.float64()), ("content_sha256", pa.string()),
    ("metadata_sha256", pa.string()), ("partition", pa.string()), ("offset", pa.int64()), ("length", pa.int64()),
    ("profile_offset", pa.int64()), ("profile_count", pa.int64()), ("profile_content_sha256", pa.string()),
    ("profile_sha256", pa.string()), ("entry_candidates", pa.list_(pa.int64())), ("evidence", pa.string()),
    ("execution", pa.string()), ("meta_file", pa.string()), ("meta_row", pa.int64()),
])
NAMES = tuple(SCHEMA.names)
META_SCHEMA = pa.schema([("id", pa.string()), ("metadata", pa.string())])
META_ROW_GROUP = 64  # metadata documents per row group: one asset's document is one small read
COMPRESSION = "zstd"


def metadata_sha256(metadata: dict[str, Any]) -> str:
    """The checksum of a metadata document (keys sorted): equal before and after a migration."""
    return hashlib.sha256(orjson.dumps(metadata, option=orjson.OPT_SORT_KEYS)).hexdigest()


def evidence_summary(execution: dict[str, Any]) -> dict[str, str]:
    """Per tracker (or check), the result of its latest evidence record."""
    out: dict[str, str] = {}
    for ev in (execution.get("admission") or {}).get("evidence") or []:
        if isinstance(ev, dict):
            out[str(ev.get("tracker") or ev.get("check"))] = str(ev.get("result"))
    return out


def asset_row(metadata: dict[str, Any], *, generation: int, partition: str, offset: int, length: int,
              profile: dict[str, Any] | None, meta_file: str, meta_row: int, checksum: bool = True
              ) -> dict[str, Any]:
    """The index row of one asset, from its full metadata document (``checksum``: with the document's
    checksum; without, it is computed when the row is written)."""
    sem, traj, execution = metadata["semantic"], metadata["trajectory"], metadata["execution"]
    prov = sem.get("provenance") or {}
    attributes = sem.get("attributes") or {}
    return {"id": metadata["id"], "generation": generation, "removed": False, "label": sem["label"],
            "aliases": list(sem.get("aliases") or []), "dataset": prov.get("dataset"),
            "source_kind": prov.get("source_kind"), "status": execution["admission"]["status"],
            "embodiment": execution.get("embodiment"), "motion_type": attributes.get("motion_type"),
            "duration_s": attributes.get("duration_s"), "num_frames": int(traj["num_frames"]),
            "fps": float(traj["fps"]), "content_sha256": traj.get("content_sha256"),
            "metadata_sha256": metadata_sha256(metadata) if checksum else None, "partition": partition, "offset": offset,
            "length": length, "profile_offset": profile and profile["offset"],
            "profile_count": profile and profile["count"],
            "profile_content_sha256": profile and profile["content_sha256"],
            "profile_sha256": profile and profile["sha256"],
            "entry_candidates": [int(f) for f in metadata["boundary"]["entry"]["candidates"]],
            "evidence": orjson.dumps(evidence_summary(execution)).decode(),
            "execution": orjson.dumps(execution).decode(), "meta_file": meta_file, "meta_row": meta_row}


def tombstone_row(asset_id: str, *, generation: int, partition: str, offset: int, length: int) -> dict[str, Any]:
    """The removal record of an asset: its rows stay in the partition until compaction."""
    row: dict[str, Any] = dict.fromkeys(NAMES)
    row.update(id=asset_id, generation=generation, removed=True, partition=partition, offset=offset, length=length,
               aliases=[], entry_candidates=[])
    return row


def rows_table(rows: Sequence[dict[str, Any]]) -> pa.Table:
    return pa.Table.from_pylist(list(rows), schema=SCHEMA)


def write_parquet(table: pa.Table, path: Path, *, row_group_size: int | None = None) -> None:
    """Write ``table`` to ``path`` atomically and durably (a rename of a synced temporary)."""
    with atomic_file(path, fsync=True) as tmp:
        pq.write_table(table, tmp, compression=COMPRESSION, row_group_size=row_group_size)


def read_rows(path: Path) -> pa.Table:
    table = pq.read_table(path, schema=SCHEMA, memory_map=True)
    return table


def write_metadata(docs: Iterable[tuple[str, bytes]], path: Path) -> None:
    """The assets' full metadata documents (embodiment fields taken out), one JSON string per row."""
    ids, texts = zip(*docs) if docs else ((), ())
    table = pa.table({"id": pa.array(ids, pa.string()), "metadata": pa.array([t.decode() for t in texts],
                                                                             pa.string())}, schema=META_SCHEMA)
    write_parquet(table, path, row_group_size=META_ROW_GROUP)


class MetadataFiles:
    """Reads metadata documents on demand, one row group at a time, keeping the files open."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._files: dict[str, pq.ParquetFile] = {}
        self._groups: dict[tuple[str, int], list[str]] = {}

    def read(self, meta_file: str, row: int) -> dict[str, Any]:
        group, index = divmod(row, META_ROW_GROUP)
        key = (meta_file, group)
        texts = self._groups.get(key)
        if texts is None:
            fh = self._files.get(meta_file)
            if fh is None:
                fh = self._files[meta_file] = pq.ParquetFile(self.root / meta_file, memory_map=True)
            texts = fh.read_row_group(group, columns=["metadata"]).column(0).to_pylist()
            if len(self._groups) > 256:
                self._groups.clear()
            self._groups[key] = texts
        return orjson.loads(texts[index])

    def read_all(self, meta_file: str) -> list[dict[str, Any]]:
        table = pq.read_table(self.root / meta_file, columns=["metadata"], memory_map=True)
        return [orjson.loads(t) for t in table.column(0).to_pylist()]
