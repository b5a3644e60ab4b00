"""Writing to a format-0.3 library: rows, then index chunk and metadata file, then the commit record.

An incremental commit (adding or removing k assets) writes the k assets' rows and profiles,
one metadata file and one index chunk of k rows, and a commit record naming the chunks since
the last checkpoint; every ``CHECKPOINT_EVERY`` chunks it also writes a checkpoint holding
every live row, so a reader never reads more than that many chunks. A whole-snapshot commit
(compaction, reindexing, patched metadata) writes a checkpoint only.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import orjson
import pyarrow as pa

from skillmotion_io.core.errors import LibraryError
from skillmotion_io.library import snapshot
from skillmotion_io.library.boundary_profiles import ProfileStore, append_profiles
from skillmotion_io.library.embodiment import shared_fields, strip
from skillmotion_io.library.entries import EntryMap
from skillmotion_io.library.index import IndexEntry, Partition, default_array_path
from skillmotion_io.library.locks import no_readers
from skillmotion_io.library.table import asset_row, rows_table, tombstone_row, write_metadata, write_parquet
from skillmotion_io.model.asset import SkillAsset


class CommitTarget(ProfileStore, Protocol):
    """What a commit reads and changes of an open, writable library (``skillmotion_io.library.store.Library``
    implements it): the index state it replaces, and the library's own array and record writers."""

    path: Path
    entries: EntryMap
    generation: int
    partitions: dict[str, Partition]
    removed: list[dict[str, Any]]
    record: snapshot.Record | None
    _arrays: dict[str, Any]

    @property
    def _loader(self) -> Callable[[dict[str, Any]], Callable[[], dict[str, Any]]]: ...

    def _frames(self, pid: str) -> Any: ...

    def _write_record(self, generation: int, **kw: Any) -> None: ...


FRAME_CHUNK_ROWS = 512


def layout(asset: SkillAsset) -> tuple[str, dict[str, tuple[int, int]]]:
    """The partition an asset belongs to and its column layout there."""
    traj = asset.trajectory
    key = json.dumps([list(traj.joint_names), list(traj.body_names or []), traj.dtype])
    pid = hashlib.sha256(key.encode()).hexdigest()[:12]
    columns: dict[str, tuple[int, int]] = {}
    start = 0
    for name, arr in traj.arrays().items():
        width = int(np.prod(arr.shape[1:]))
        columns[name] = (start, start + width)
        start += width
    return pid, columns


def packed_rows(asset: SkillAsset) -> np.ndarray:
    traj = asset.trajectory
    T = traj.num_frames
    return np.concatenate([np.asarray(a).reshape(T, -1) for a in traj.arrays().values()], axis=1)


Staged = dict[str, list[tuple[SkillAsset, np.ndarray]]]


def _stage(lib: CommitTarget, assets: Iterable[SkillAsset], replace: bool
           ) -> tuple[Staged, dict[str, dict[str, tuple[int, int]]], list[tuple[SkillAsset, IndexEntry]]]:
    """Assets whose rows are to be written, by partition, with their layouts; and the replacements whose
    frames and entry candidates are those stored (only metadata changes: their rows are reused)."""
    pending: Staged = {}
    layouts: dict[str, dict[str, tuple[int, int]]] = {}
    same_rows: list[tuple[SkillAsset, IndexEntry]] = []
    staged: set[str] = set()
    for asset in assets:
        if asset.id in staged:
            raise LibraryError(f"asset id {asset.id!r} given twice in one write", path=lib.path, code="SKM601")
        staged.add(asset.id)
        old = lib.entries.get(asset.id)
        content = asset.trajectory.content_sha256()
        if old is not None and not replace:
            if old.content_sha256 == content:
                continue
            raise LibraryError(f"asset {asset.id!r} already exists with other content "
                               "(pass replace=True to overwrite)", path=lib.path, code="SKM601")
        pid, columns = layout(asset)
        known = lib.partitions.get(pid)
        if known is not None and known.columns != columns:
            raise LibraryError(f"asset {asset.id!r} does not fit partition {pid}", path=lib.path, code="SKM601")
        if old is not None and old.content_sha256 == content and old.partition == pid and old.profile is not None \
                and old.entry_candidates == tuple(asset.boundary.entry.candidates):
            same_rows.append((asset, old))
            continue
        layouts[pid] = columns
        pending.setdefault(pid, []).append((asset, packed_rows(asset)))
    return pending, layouts, same_rows


def _ensure_frames(lib: CommitTarget, pid: str, width: int, dtype: np.dtype, rows: int) -> Any:
    if pid not in lib.partitions and pid not in lib._arrays:
        arr = lib.create_rows(default_array_path(pid), (rows, width), dtype, FRAME_CHUNK_ROWS)
        lib._arrays[pid] = arr
        return arr
    arr = lib._frames(pid)
    if arr.shape[0] < rows:
        arr.resize((rows, width))
    return arr


def add_assets(lib: CommitTarget, assets: Iterable[SkillAsset], *, replace: bool) -> int:
    pending, layouts, same_rows = _stage(lib, assets, replace)
    if not pending and not same_rows:
        return 0
    generation = lib.generation + 1
    snapshot.remove_uncommitted(lib.path, lib.generation)
    meta_file = snapshot.new_name(snapshot.META_DIR, generation)
    parts = dict(lib.partitions)
    added: dict[str, IndexEntry] = {}
    docs: list[tuple[str, bytes]] = []
    for pid, items in pending.items():
        block = np.concatenate([rows for _, rows in items], axis=0)
        part = parts.get(pid)
        start = part.num_rows if part else 0
        frames = _ensure_frames(lib, pid, block.shape[1], block.dtype, start + block.shape[0])
        frames[start:start + block.shape[0]] = block
        profiles, records = append_profiles(lib, pid, [asset for asset, _ in items], part.profiles if part else None)
        shared = part.shared if part and part.shared is not None else \
            shared_fields(items[0][0].to_metadata()["trajectory"])
        offset = start
        for asset, rows in items:
            meta = asset.to_metadata()
            prof = records[asset.id]
            row = asset_row(meta, generation=generation, partition=pid, offset=offset, length=rows.shape[0],
                            profile=prof.to_dict(), meta_file=meta_file, meta_row=len(docs))
            docs.append((asset.id, orjson.dumps(strip(meta, shared))))
            added[asset.id] = IndexEntry(id=asset.id, partition=pid, offset=offset, length=rows.shape[0], row=row,
                                         profile=prof, document=meta)
            offset += rows.shape[0]
        parts[pid] = Partition(pid=pid, dtype=str(block.dtype), columns=layouts[pid], num_rows=offset,
                               array=part.array if part else None, profiles=profiles, shared=shared)
        snapshot.write_shared(lib.path, pid, shared)
    for asset, old in same_rows:  # new metadata over the rows and profile already stored
        meta = asset.to_metadata()
        row = asset_row(meta, generation=generation, partition=old.partition, offset=old.offset, length=old.length,
                        profile=old.profile.to_dict() if old.profile else None, meta_file=meta_file,
                        meta_row=len(docs))
        docs.append((asset.id, orjson.dumps(strip(meta, parts[old.partition].shared or {}))))
        added[asset.id] = IndexEntry(id=asset.id, partition=old.partition, offset=old.offset, length=old.length,
                                     row=row, profile=old.profile, document=meta)
    write_metadata(docs, lib.path / meta_file)
    _commit_rows(lib, generation, parts, [dict(e.row) for e in added.values()], added=added, removed_ids=set(),
                 removed=lib.removed)
    return len(added)


def remove_assets(lib: CommitTarget, ids: list[str]) -> int:
    if not ids:
        return 0
    generation = lib.generation + 1
    snapshot.remove_uncommitted(lib.path, lib.generation)
    gone = [lib.entries[i] for i in ids]
    rows = [tombstone_row(e.id, generation=generation, partition=e.partition, offset=e.offset, length=e.length)
            for e in gone]
    records = [{"id": e.id, "partition": e.partition, "offset": e.offset, "length": e.length,
                "generation": generation} for e in gone]
    _commit_rows(lib, generation, dict(lib.partitions), rows, added={}, removed_ids=set(ids),
                 removed=[r for r in lib.removed if r["id"] not in set(ids)] + records)
    return len(gone)


def _commit_rows(lib: CommitTarget, generation: int, parts: dict[str, Partition], rows: list[dict[str, Any]], *,
                 added: dict[str, IndexEntry], removed_ids: set[str], removed: list[dict[str, Any]]) -> None:
    """Write one index chunk (and a checkpoint when due), then the record; update ``lib`` to the new snapshot."""
    assert lib.record is not None
    chunk = snapshot.new_name(snapshot.CHUNK_DIR, generation)
    write_parquet(rows_table(rows), lib.path / chunk)
    entries = lib.entries.with_changes(added, removed_ids)
    base, chunks = lib.record.base, (*lib.record.chunks, chunk)
    checkpoint = len(chunks) >= snapshot.CHECKPOINT_EVERY
    if checkpoint:
        base, chunks = _write_checkpoint(lib, generation, entries, removed, restamp=False), ()
    lib._write_record(generation, base=base, chunks=chunks, partitions=parts, assets=len(entries))
    lib.record = snapshot.Record(generation=generation, base=base, chunks=tuple(chunks), partitions=parts,
                                 assets=len(entries))
    lib.generation, lib.partitions, lib.entries, lib.removed = generation, parts, entries, removed
    if checkpoint:
        drop_superseded(lib)


def _write_checkpoint(lib: CommitTarget, generation: int, entries: EntryMap, removed: list[dict[str, Any]], *,
                      restamp: bool) -> str:
    """Every live row and removal record, in one file; metadata not yet in a file is written first."""
    unfiled = [e for e in entries.overlay.values() if not e.row.get("meta_file")]
    meta_file = snapshot.new_name(snapshot.META_DIR, generation)
    docs: list[tuple[str, bytes]] = []
    overlay_rows: list[dict[str, Any]] = []
    for e in entries.overlay.values():
        if not e.row.get("meta_file"):
            shared = lib.partitions[e.partition].shared or {}
            e = _refiled(e, meta_file, len(docs))
            docs.append((e.id, orjson.dumps(strip(e.metadata, shared))))
        overlay_rows.append(e.to_row(generation=generation if restamp else None))
    if unfiled:
        write_metadata(docs, lib.path / meta_file)
    tomb = [tombstone_row(r["id"], generation=int(r.get("generation", generation)), partition=r["partition"],
                          offset=int(r["offset"]), length=int(r["length"])) for r in removed]
    base = entries.live_table()
    if restamp and base.num_rows:
        base = base.set_column(base.column_names.index("generation"), "generation",
                               pa.array([generation] * base.num_rows, pa.int64()))
    table = pa.concat_tables([base, rows_table(overlay_rows + tomb)])
    name = snapshot.new_name(snapshot.CHECKPOINT_DIR, generation)
    write_parquet(table, lib.path / name)
    return name


def _refiled(e: IndexEntry, meta_file: str, meta_row: int) -> IndexEntry:
    row = {**e.row, "meta_file": meta_file, "meta_row": meta_row}
    return IndexEntry(id=e.id, partition=e.partition, offset=e.offset, length=e.length, row=row, profile=e.profile,
                      document=e.document, loader=e.loader)


def commit_full(lib: CommitTarget, parts: dict[str, Partition], entries: dict[str, IndexEntry],
                removed: list[dict[str, Any]]) -> None:
    """Commit ``entries`` as the whole new snapshot: one checkpoint (every row restamped), then the record."""
    generation = lib.generation + 1
    snapshot.remove_uncommitted(lib.path, lib.generation)
    for pid, p in parts.items():
        if p.shared is not None:
            snapshot.write_shared(lib.path, pid, p.shared)
    whole = EntryMap(None, lib._loader, overlay=dict(entries))
    base = _write_checkpoint(lib, generation, whole, removed, restamp=True)
    lib._write_record(generation, base=base, chunks=(), partitions=parts, assets=len(entries))
    lib.record = snapshot.Record(generation=generation, base=base, chunks=(), partitions=parts, assets=len(entries))
    table, _ = snapshot.read_snapshot_rows(lib.path, lib.record)
    lib.generation, lib.partitions, lib.removed = generation, parts, removed
    lib.entries = EntryMap(table, lib._loader)


def drop_superseded(lib: CommitTarget) -> list[str]:
    """Delete index files the committed snapshot no longer needs, only while no reader has the library open."""
    if lib.record is None:
        return []
    meta_files = set(lib.entries.table.column("meta_file").to_pylist()) | \
        {e.row.get("meta_file") for e in lib.entries.overlay.values()}
    files = snapshot.superseded(lib.path, lib.record, {m for m in meta_files if m})
    with no_readers(lib.path) as free:
        if not free:
            return []
        for f in files:
            f.unlink(missing_ok=True)
    return [str(f.relative_to(lib.path)) for f in files]
