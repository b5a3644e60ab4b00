"""The library store: many assets in one Zarr v3 group, concatenated, with a columnar index.

A group per clip was measured at ~17 s per 1000 clips; concatenated arrays with a
clip index write in under a second. Layout (SPEC.md section 8.3, format 0.3):

    LIB.skm-lib/zarr.json              Zarr group, attributes {"skillmotion_library": {...}}
    LIB.skm-lib/index/                 the index: a commit log over Parquet chunks (:mod:`.snapshot`)
    LIB.skm-lib/meta/                  the assets' full metadata documents, read on demand
    LIB.skm-lib/parts/<pid>/frames     (rows, D) array: every per-frame value of an asset in one row
    LIB.skm-lib/parts/<pid>/profiles   (rows, W) float64: the state at each entry candidate of an asset
                                       (its boundary profile, :mod:`skillmotion_io.library.boundary_profiles`)

Assets whose joint names, body names and dtype agree share a partition. A commit record is
the commit point: rows are written first, then the index chunk, then the record, so a crash
leaves the previous snapshot intact (rows past ``num_rows`` are ignored and overwritten by the
next write). Removing assets commits removal records; their rows stay until
:mod:`skillmotion_io.library.compact` rewrites the partitions. A format-0.2 library
(``index.json``) opens for reading; ``skillmotion library upgrade`` migrates it.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import zarr
import zarr.storage

from skillmotion_io.core.errors import LibraryError
from skillmotion_io.core.findings import Report
from skillmotion_io.core.raw import RawAsset
from skillmotion_io.integrity import verification_enabled, verify_library_rows
from skillmotion_io.library import snapshot
from skillmotion_io.library.embodiment import restore
from skillmotion_io.library.entries import EntryMap
from skillmotion_io.library.index import IndexEntry, Partition, default_array_path
from skillmotion_io.library.legacy import INDEX_FILE, read_legacy
from skillmotion_io.library.locks import reader_lock
from skillmotion_io.library.resident import parsing, released
from skillmotion_io.library.table import MetadataFiles, metadata_sha256
from skillmotion_io.model.asset import SkillAsset

LIBRARY_SUFFIX = ".skm-lib"
GROUP_KEY = "skillmotion_library"
CHUNK_ROWS = 512
KIND = snapshot.KIND
__all__ = ["CHUNK_ROWS", "INDEX_FILE", "IndexEntry", "Library", "Partition", "holds_index", "is_library",
           "open_library"]


def is_library(path: str | Path) -> bool:
    p = Path(path)
    return p.is_dir() and ((p / INDEX_FILE).is_file() or snapshot.has_log(p) or p.name.endswith(LIBRARY_SUFFIX))


def holds_index(path: str | Path) -> bool:
    """Whether ``path`` is a library something was committed to: a 0.3 commit log or a 0.2 ``index.json``
    (a folder named like a library but still empty is not)."""
    p = Path(path)
    return p.is_dir() and ((p / INDEX_FILE).is_file() or snapshot.has_log(p))


class Documents:
    """The assets' full metadata documents, read from their metadata files on demand and checked."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.files = MetadataFiles(path)
        self.shared: dict[str, dict[str, Any]] = {}  # pid -> embodiment fields (never change once written)

    def read(self, row: dict[str, Any]) -> dict[str, Any]:
        pid = row["partition"]
        try:
            shared = self.shared.get(pid)
            if shared is None:
                shared = self.shared[pid] = snapshot._shared(self.path, pid)
            doc = restore(self.files.read(row["meta_file"], int(row["meta_row"])), shared)
        except LibraryError:
            raise
        except Exception as exc:  # noqa: BLE001 - a missing or damaged metadata file
            raise LibraryError(f"metadata of {row['id']!r} unreadable in {row['meta_file']} "
                               f"({type(exc).__name__}: {exc})", path=self.path / str(row["meta_file"]),
                               code="SKM601", field="meta_file") from None
        if metadata_sha256(doc) != row["metadata_sha256"]:
            raise LibraryError(f"metadata of {row['id']!r} in {row['meta_file']} does not match its checksum",
                               path=self.path / str(row["meta_file"]), code="SKM601", field="metadata_sha256")
        return doc


class Library:
    """A library store opened for reading (``mode='r'``) or appending (``mode='a'``).

    A reader sees the snapshot committed when it opened, whatever writers commit meanwhile."""

    def __init__(self, path: str | Path, *, mode: str = "r") -> None:
        self.path = Path(path)
        self.mode = mode
        self._lock_fh: Any = None
        self._reader_fd: int | None = None
        self.record: snapshot.Record | None = None
        self._resident = 0  # blocks of long-lived objects made from this library (:meth:`resident`)
        if mode == "a":
            self._refuse_foreign()
            self.path.mkdir(parents=True, exist_ok=True)
            self._lock_fh = open(self.path / ".lock", "w")
            fcntl.flock(self._lock_fh, fcntl.LOCK_EX)
        elif not is_library(self.path):
            raise LibraryError("not a SkillMotion library (no index)", path=self.path, code="SKM601")
        else:
            self._reader_fd = reader_lock(self.path)
        try:
            if mode == "a":
                self._create_if_missing()  # under the lock: two writers creating one library make it once
            self._load_index()
        except BaseException:
            self.close()
            raise
        self._arrays: dict[str, zarr.Array] = {}
        self._store = zarr.storage.LocalStore(self.path, read_only=mode == "r")

    # -- lifecycle -------------------------------------------------------------------
    def __enter__(self) -> Library:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._lock_fh is not None:
            fcntl.flock(self._lock_fh, fcntl.LOCK_UN)
            self._lock_fh.close()
            self._lock_fh = None
        fd = getattr(self, "_reader_fd", None)
        if fd is not None:
            os.close(fd)  # closing releases the shared lock
            self._reader_fd = None
        for _ in range(getattr(self, "_resident", 0)):
            released()
        self._resident = 0

    def __del__(self, _finalizing: Callable[[], bool] = sys.is_finalizing) -> None:
        # a reader nobody closed must not hold back compaction for ever; at interpreter exit the modules
        # close() needs may be gone already, and the process's exit releases its locks anyway
        if not _finalizing():
            self.close()

    def _refuse_foreign(self) -> None:
        """A library is created only where nothing else is: a missing or empty directory (or our own start)."""
        if self.path.exists() and not self.path.is_dir():
            raise LibraryError("exists and is not a directory: cannot hold a library", path=self.path,
                               code="SKM601")
        if not self.path.is_dir() or (self.path / INDEX_FILE).is_file() or snapshot.has_log(self.path):
            return
        other = sorted(p.name for p in self.path.iterdir() if p.name not in (".lock", "zarr.json", "index"))
        if other:
            raise LibraryError(f"not a SkillMotion library (no index) and not empty ({', '.join(other[:3])}"
                               f"{' ...' if len(other) > 3 else ''}): refusing to create a library over it",
                               path=self.path, code="SKM601")

    def _create_if_missing(self) -> None:
        if (self.path / INDEX_FILE).is_file() or snapshot.has_log(self.path):
            return
        self._refuse_foreign()  # again, under the lock
        if not (self.path / "zarr.json").is_file():  # never overwrite=True: it deletes the directory's content
            zarr.create_group(zarr.storage.LocalStore(self.path), zarr_format=3,
                              attributes={GROUP_KEY: {"format_version": snapshot.LIBRARY_FORMAT, "kind": KIND}})
        snapshot.remove_uncommitted(self.path, 0)
        self._write_record(1, base=None, chunks=(), partitions={}, assets=0)

    def _load_index(self) -> None:
        self._documents = Documents(self.path)
        if not snapshot.has_log(self.path):
            with self.resident():  # a 0.2 index parses into many objects: kept out of the collector's way
                legacy = read_legacy(self.path)
            self.format_version, self.generation = legacy.format_version, legacy.generation
            self.partitions, self.removed = legacy.partitions, legacy.removed
            self.entries = EntryMap(None, self._loader, overlay=legacy.entries)
            return
        self.record = snapshot.latest_record(self.path)
        table, removed = snapshot.read_snapshot_rows(self.path, self.record)
        self.format_version, self.generation = snapshot.LIBRARY_FORMAT, self.record.generation
        self.partitions, self.removed = self.record.partitions, removed
        self.entries = EntryMap(table, self._loader)

    @property
    def _loader(self) -> Callable[[dict[str, Any]], Callable[[], dict[str, Any]]]:
        """Row -> its metadata reader; it holds the metadata files, not the library, so that an unclosed
        reader is freed (and unlocks) as soon as it is dropped."""
        documents = self._documents
        documents.shared.update({pid: p.shared for pid, p in self.partitions.items() if p.shared is not None})
        return lambda row: partial(documents.read, row)

    def _write_record(self, generation: int, **kw: Any) -> None:
        snapshot.commit_record(self.path, generation, **kw)

    @contextlib.contextmanager
    def resident(self) -> Iterator[None]:
        """Make many objects that live while this library is open inside this block (a 0.2 index parsed, a
        composer's screened clips): no collection runs during it, and what it made stays out of the
        collector's way until the library closes (:mod:`skillmotion_io.library.resident`)."""
        with parsing():
            self._resident += 1
            yield

    # -- reading ---------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.entries)

    def __contains__(self, asset_id: object) -> bool:
        return asset_id in self.entries

    def ids(self) -> list[str]:
        return list(self.entries)

    def entry(self, asset_id: str) -> IndexEntry:
        try:
            return self.entries[asset_id]
        except KeyError:
            raise LibraryError(f"no asset {asset_id!r} in the library{self._similar(asset_id)}", path=self.path,
                               code="SKM602", field="id") from None

    def _similar(self, asset_id: str) -> str:
        near = [i for i in self.entries if asset_id.lower() in i.lower()][:5]
        return f"; similar: {', '.join(near)}" if near else ""

    def open_rows(self, path: str, *, write: bool = False) -> zarr.Array:
        """A Zarr array of the library (a partition's frames or profiles) by its path in the library."""
        return zarr.open_array(self._store, path=path, mode="r+" if write else "r")

    def create_rows(self, path: str, shape: tuple[int, int], dtype: np.dtype, chunk_rows: int) -> zarr.Array:
        """A new Zarr array in the library (replacing any uncommitted one at ``path``)."""
        return zarr.create_array(self._store, name=path, shape=shape, dtype=dtype, chunks=(chunk_rows, shape[1]),
                                 zarr_format=3, overwrite=True)

    def _frames(self, pid: str) -> zarr.Array:
        arr = self._arrays.get(pid)
        if arr is None:
            part = self.partitions.get(pid)
            arr = self.open_rows(part.array_path if part is not None else default_array_path(pid),
                                 write=self.mode != "r")
            self._arrays[pid] = arr
        return arr

    def _split(self, e: IndexEntry, rows: np.ndarray) -> dict[str, np.ndarray]:
        """An asset's packed rows back into its named arrays."""
        part = self.partitions[e.partition]
        traj = part.shared if part.shared and "joint_names" in part.shared else e.metadata["trajectory"]
        n = len(traj["joint_names"])
        B = len(traj.get("body_names") or [])
        arrays = {}
        for name, (start, stop) in part.columns.items():
            block = rows[:, start:stop]
            if name.startswith("body_"):
                block = block.reshape(e.length, B, -1)
            elif name.startswith("joint_"):
                block = block.reshape(e.length, n)
            arrays[name] = np.ascontiguousarray(block)
        return arrays

    def read_arrays(self, asset_id: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """Metadata and arrays of one asset (one contiguous read)."""
        e = self.entry(asset_id)
        rows = np.asarray(self._frames(e.partition)[e.offset:e.offset + e.length])
        return e.metadata, self._split(e, rows)

    def get(self, asset_id: str) -> SkillAsset:
        meta, arrays = self.read_arrays(asset_id)
        return _verified(self, self.entry(asset_id), arrays)

    def get_many(self, asset_ids: Iterable[str]) -> list[SkillAsset]:
        """Several assets, in the order asked, with one read per partition where that pays.

        Reading assets one by one is bound by Zarr's per-call overhead (about 3 ms an
        asset); when the requested rows fill at least half of their covering span, the
        span is read once and sliced.
        """
        ids = list(asset_ids)
        by_part: dict[str, list[IndexEntry]] = {}
        for aid in ids:
            e = self.entry(aid)
            by_part.setdefault(e.partition, []).append(e)
        out: dict[str, SkillAsset] = {}
        for pid, entries in by_part.items():
            lo = min(e.offset for e in entries)
            hi = max(e.offset + e.length for e in entries)
            if 2 * sum(e.length for e in entries) >= hi - lo:
                block = np.asarray(self._frames(pid)[lo:hi])
                for e in entries:
                    rows = block[e.offset - lo:e.offset - lo + e.length]
                    out[e.id] = _verified(self, e, self._split(e, rows))
            else:
                for e in entries:
                    out[e.id] = self.get(e.id)
        return [out[aid] for aid in ids]

    def __iter__(self) -> Iterator[SkillAsset]:
        for asset_id in self.entries:
            yield self.get(asset_id)

    def query(self, *, label: str | None = None, status: str | None = None,
              predicate: Callable[[IndexEntry], bool] | None = None) -> list[IndexEntry]:
        """Entries whose label or alias equals ``label`` (case-insensitive) and status matches (over the
        index columns; ``predicate`` then runs on each)."""
        found = self.entries.select(label=label, status=None if status is None else (status,))
        return [e for e in found if predicate is None or predicate(e)]

    # -- writing ---------------------------------------------------------------------
    def add(self, asset: SkillAsset, *, replace: bool = False) -> None:
        self.add_many([asset], replace=replace)

    def add_many(self, assets: Iterable[SkillAsset], *, replace: bool = False) -> int:
        """Append assets in one commit; returns how many were added.

        An id already present is replaced when ``replace``; otherwise it is skipped when
        its content checksum is unchanged (so reruns are idempotent) and an error when not.
        """
        from skillmotion_io.library.commit import add_assets

        self._writable()
        return add_assets(self, assets, replace=replace)

    def remove(self, asset_ids: Iterable[str], *, missing_ok: bool = True) -> int:
        """Drop assets in one commit of removal records; returns how many.

        Their rows stay until the library is compacted. Unknown ids are ignored, or with
        ``missing_ok=False`` an SKM602 error before anything changes.
        """
        from skillmotion_io.library.commit import remove_assets

        self._writable()
        ids = list(dict.fromkeys(asset_ids))
        unknown = [i for i in ids if i not in self.entries]
        if unknown and not missing_ok:
            raise LibraryError(f"no asset {', '.join(map(repr, unknown))} in the library{self._similar(unknown[0])}; "
                               "nothing removed", path=self.path, code="SKM602", field="id")
        return remove_assets(self, [i for i in ids if i in self.entries])

    def _writable(self) -> None:
        if self.mode != "a":
            raise LibraryError("library opened read-only", path=self.path, code="SKM601")
        if self.record is None:
            raise LibraryError(f"library format {self.format_version} is read-only to this version: run "
                               f"'skillmotion library upgrade {self.path}' first", path=self.path, code="SKM202")

    def _commit(self, parts: dict[str, Partition], entries: dict[str, IndexEntry], *,
                removed: list[dict[str, Any]] | None = None) -> None:
        """Commit a whole new snapshot (a checkpoint); ``removed`` replaces the removal records."""
        from skillmotion_io.library.commit import commit_full

        self._writable()
        commit_full(self, parts, entries, self.removed if removed is None else removed)


def _verified(lib: Library, e: IndexEntry, arrays: dict[str, np.ndarray]) -> SkillAsset:
    """The asset of ``e`` from its rows, checked against its content checksum before the data is used (SKM107);
    the asset keeps the checksum so checked, so nothing that reads it hashes its arrays again."""
    verify_library_rows(lib, e, arrays)
    asset = SkillAsset.from_parts(e.metadata, arrays)
    stored = e.metadata["trajectory"].get("content_sha256")
    if stored is not None and verification_enabled():
        asset.trajectory.known_checksum(stored)
    return asset


def open_library(path: str | Path, mode: str = "r") -> Library:
    return Library(path, mode=mode)


def validate_library(path: str | Path, run_layers: Callable[[RawAsset], Report]) -> list[Report]:
    """One report per asset (path ``LIB#id``), or one SKM601 report when the store is broken."""
    try:
        lib = Library(path, mode="r")
    except LibraryError as exc:
        report = Report(path=str(path))
        report.add(exc.code if exc.code in ("SKM601", "SKM202") else "SKM601", exc.field or "index", exc.message)
        return [report]
    reports = []
    for asset_id in lib.ids():
        label = f"{path}#{asset_id}"
        try:
            meta, arrays = lib.read_arrays(asset_id)
        except Exception as exc:  # a damaged chunk in the store: report it against this asset
            report = Report(path=label, asset_id=asset_id)
            report.add("SKM105", f"parts/{lib.entries[asset_id].partition}/frames",
                       f"library rows unreadable: {type(exc).__name__}: {exc}")
            reports.append(report)
            continue
        reports.append(run_layers(RawAsset(path=label, container="library", metadata=meta, arrays=arrays)))
    return reports
