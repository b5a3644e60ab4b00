"""Compaction: rewrite a library's partitions without the rows no asset refers to.

Removing or replacing assets leaves their rows in the partition arrays. Compaction
copies the live rows of each such partition into a new array beside the old one
(``parts/<pid>/frames-<generation>``), makes it durable, and then replaces
``index.json``, whose partitions name the new arrays: that rename is the only commit
point. Until it, the index names only the old arrays, which compaction never writes;
after it, only the new ones. A kill at any moment therefore leaves the old library or
the new one, never a mix. Arrays the committed index does not name (the old ones; the new
ones of a killed compaction) are deleted after the commit and at the start of the next
compaction, under the writer's lock, and only while no reader holds the library open (a
reader's shared lock on the directory, :func:`~skillmotion_io.library.store.reader_lock`):
a reader may still be using an index that names them.
"""

from __future__ import annotations

import os
import re
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from skillmotion_io.core.errors import LibraryError
from skillmotion_io.core.records import JsonRecord
from skillmotion_io.library.boundary_profiles import DTYPE, ProfileArray, ProfileRecord, write_rows
from skillmotion_io.library.commit import drop_superseded
from skillmotion_io.library.locks import no_readers
from skillmotion_io.library.store import CHUNK_ROWS, INDEX_FILE, Library, Partition, is_library

BLOCK_ROWS = CHUNK_ROWS * 16  # rows copied per write (whole chunks)
ARRAY_NAME = re.compile(r"^(frames|profiles)(-\d+)?$")


@dataclass
class CompactionResult(JsonRecord, order=(..., "rows_freed", "bytes_freed"), coerce=False):
    library: str
    generation_before: int
    generation: int
    assets: int
    rows_before: int  # committed rows, live or not
    rows_after: int
    bytes_before: int  # on disk under parts/
    bytes_after: int
    partitions_rewritten: list[str] = field(default_factory=list)
    partitions_dropped: list[str] = field(default_factory=list)  # no live rows left
    arrays_removed: list[str] = field(default_factory=list)  # the old arrays, and any no committed index named
    arrays_kept: list[str] = field(default_factory=list)  # such arrays left while a reader has the library open
    seconds: float = 0.0

    @property
    def rows_freed(self) -> int:
        return self.rows_before - self.rows_after

    @property
    def bytes_freed(self) -> int:
        return self.bytes_before - self.bytes_after


def dead_rows(lib: Library) -> dict[str, int]:
    """Per partition, committed rows no asset refers to (removed or replaced): what compaction frees."""
    live = dict.fromkeys(lib.partitions, 0)
    for e in lib.entries.values():
        live[e.partition] = live.get(e.partition, 0) + e.length
    return {pid: p.num_rows - live[pid] for pid, p in lib.partitions.items()}


def compact_library(path: str | Path, *, on_step: Callable[[str], None] | None = None,
                    block_rows: int = BLOCK_ROWS) -> CompactionResult:
    """Compact the library at ``path`` (holding its writer lock); a library with no dead rows is left as is.

    ``on_step`` is called after every step (``rows PID N/M``, ``written PID``, ``synced``,
    ``committed``, ``cleaned``): progress, and the points at which the tests kill it.
    """
    started = time.perf_counter()
    step = on_step or (lambda _name: None)
    if not is_library(path):  # opening for writing would create one
        raise LibraryError("not a SkillMotion library (no index.json)", path=path, code="SKM601")
    with Library(path, mode="a") as lib:
        result = CompactionResult(library=str(path), generation_before=lib.generation, generation=lib.generation,
                                  assets=len(lib), rows_before=sum(p.num_rows for p in lib.partitions.values()),
                                  rows_after=0, bytes_before=_disk_bytes(lib.path / "parts"), bytes_after=0)
        remove_strays(lib, result)
        dead = dead_rows(lib)
        # dead rows, or rows past num_rows that an interrupted write left in the array
        todo = [pid for pid, n in dead.items() if n > 0 or lib._frames(pid).shape[0] > lib.partitions[pid].num_rows]
        if todo:
            generation = lib.generation + 1
            parts = dict(lib.partitions)
            moved: dict[str, dict[str, int]] = {}  # pid -> asset id -> new offset
            records: dict[str, ProfileRecord] = {}  # the moved assets' boundary profiles, at their new rows
            for pid in todo:
                part = lib.partitions[pid]
                if dead[pid] == part.num_rows:
                    del parts[pid]
                    result.partitions_dropped.append(pid)
                    continue
                new_part, offsets = _rewrite(lib, part, f"parts/{pid}/frames-{generation}", block_rows, step)
                parts[pid], kept = _rewrite_profiles(lib, new_part, generation)
                moved[pid] = offsets
                records.update(kept)
                result.partitions_rewritten.append(pid)
                step(f"written {pid}")
            for pid in moved:
                fsync_tree(lib.path / parts[pid].array_path)
                profiles = parts[pid].profiles
                if profiles is not None:
                    fsync_tree(lib.path / profiles.array)
            fsync_tree(lib.path / "parts", files=False)
            step("synced")
            entries = {aid: e if e.partition not in moved else
                       replace(e, offset=moved[e.partition][aid], profile=records.get(aid))
                       for aid, e in lib.entries.items()}
            lib._commit(parts, entries, removed=[])
            lib._arrays.clear()
            step("committed")
            remove_strays(lib, result)
            step("cleaned")
        result.generation = lib.generation
        result.rows_after = sum(p.num_rows for p in lib.partitions.values())
    result.bytes_after = _disk_bytes(Path(path) / "parts")
    result.seconds = round(time.perf_counter() - started, 3)
    return result


def _rewrite(lib: Library, part: Partition, array_path: str, block_rows: int,
             step: Callable[[str], None]) -> tuple[Partition, dict[str, int]]:
    """Copy a partition's live rows, in their stored order, into a new array; the old one is only read."""
    live = sorted((e for e in lib.entries.values() if e.partition == part.pid), key=lambda e: e.offset)
    offsets: dict[str, int] = {}
    spans: list[list[int]] = []  # contiguous [start, stop) runs of live rows in the old array
    total = 0
    for e in live:
        offsets[e.id] = total
        total += e.length
        if spans and spans[-1][1] == e.offset:
            spans[-1][1] = e.offset + e.length
        else:
            spans.append([e.offset, e.offset + e.length])
    old = lib._frames(part.pid)
    new = lib.create_rows(array_path, (total, part.width), np.dtype(part.dtype), CHUNK_ROWS)
    block = max(CHUNK_ROWS, block_rows // CHUNK_ROWS * CHUNK_ROWS)
    buf = np.empty((0, part.width), dtype=new.dtype)
    written = 0
    for start, stop in spans:
        for lo in range(start, stop, block):
            buf = np.concatenate([buf, np.asarray(old[lo:min(stop, lo + block)])], axis=0)
            while buf.shape[0] >= block or (buf.shape[0] and written + buf.shape[0] == total):
                n = min(block, buf.shape[0])
                new[written:written + n] = buf[:n]
                written, buf = written + n, buf[n:]
                step(f"rows {part.pid} {written}/{total}")
    assert written == total, (written, total)
    return replace(part, num_rows=total, array=array_path), offsets


def _rewrite_profiles(lib: Library, part: Partition, generation: int) -> tuple[Partition, dict[str, ProfileRecord]]:
    """Copy the profile rows of a partition's live assets into a new array, as its frames were copied.

    Rows are copied as stored (readers verify them); a profile array that cannot be read is
    dropped, and its assets read as unprofiled until ``skillmotion library reindex``.
    """
    old = part.profiles
    live = sorted((e for e in lib.entries.values() if e.partition == part.pid and e.profile is not None),
                  key=lambda e: e.offset)
    if old is None or not live:
        return replace(part, profiles=None), {}
    try:
        rows = np.asarray(lib.open_rows(old.array)[0:old.num_rows], dtype=DTYPE)
    except Exception:
        return replace(part, profiles=None), {}
    blocks, records, offset = [], {}, 0
    for e in live:
        rec = e.profile
        assert rec is not None
        block = rows[rec.offset:rec.offset + rec.count]
        blocks.append(block)
        records[e.id] = replace(rec, offset=offset, count=len(block))
        offset += len(block)
    path = f"parts/{part.pid}/profiles-{generation}"
    write_rows(lib, path, 0, np.concatenate(blocks), fresh=True)
    return replace(part, profiles=ProfileArray(array=path, num_rows=offset, columns=old.columns)), records


def remove_strays(lib: Library, result: CompactionResult | Any) -> None:
    """Delete partition arrays and index temporaries that the committed index does not name.

    Arrays are deleted only while no reader holds the library open (its shared lock on the
    directory): a reader may hold an older index that names them. Otherwise they are listed
    in ``arrays_kept`` and the next compaction deletes them.
    """
    for tmp in lib.path.glob(f".{INDEX_FILE}.tmp-*"):
        tmp.unlink(missing_ok=True)
    drop_superseded(lib)  # index chunks, records and metadata files the snapshot no longer names
    named = {p.array_path for p in lib.partitions.values()} | \
        {p.profiles.array for p in lib.partitions.values() if p.profiles is not None}
    parts_dir = lib.path / "parts"
    strays = sorted(arr for pid_dir in (parts_dir.iterdir() if parts_dir.is_dir() else []) if pid_dir.is_dir()
                    for arr in pid_dir.iterdir()
                    if arr.is_dir() and ARRAY_NAME.match(arr.name) and f"parts/{pid_dir.name}/{arr.name}" not in named)
    rel = [f"parts/{a.parent.name}/{a.name}" for a in strays]
    with no_readers(lib.path) as free:
        if not free:
            result.arrays_kept = sorted(set(result.arrays_kept) | set(rel))
            return
        for arr, name in zip(strays, rel):
            shutil.rmtree(arr)
            result.arrays_removed.append(name)
        result.arrays_kept = []
        for pid_dir in parts_dir.iterdir() if parts_dir.is_dir() else []:
            if pid_dir.is_dir() and pid_dir.name not in lib.partitions and not any(p.is_dir() for p in pid_dir.iterdir()):
                shutil.rmtree(pid_dir)


def fsync_tree(root: Path, *, files: bool = True) -> None:
    """Make a written array durable before the index names it (files, then their directories)."""
    if not root.exists():
        return
    dirs = [root]
    for dirpath, dirnames, filenames in os.walk(root):
        dirs += [Path(dirpath) / d for d in dirnames]
        for name in filenames if files else ():
            with open(Path(dirpath) / name, "rb") as fh:
                os.fsync(fh.fileno())
    for d in reversed(dirs):
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _disk_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file()) if root.is_dir() else 0
