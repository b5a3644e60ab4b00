"""The library store: many assets in one Zarr v3 group, concatenated, with an index.

A group per clip was measured at ~17 s per 1000 clips; concatenated arrays with a
clip index write in under a second. Layout (SPEC.md section 8.3):

    LIB.skm-lib/zarr.json              Zarr group, attributes {"skillmotion_library": {...}}
    LIB.skm-lib/index.json             the index: partitions, assets (id, rows, metadata, profile)
    LIB.skm-lib/parts/<pid>/frames     (rows, D) array: every per-frame value of an asset in one row
    LIB.skm-lib/parts/<pid>/profiles   (rows, W) float64: the state at each entry candidate of an asset
                                       (its boundary profile, :mod:`skillmotion_io.library.profiles`)

Assets whose joint names, body names and dtype agree share a partition. ``index.json``
is the commit point: rows are written first, then the index is replaced atomically,
so a crash leaves the previous library intact (rows past ``num_rows`` are ignored
and overwritten by the next write). Removing assets drops their entries and records
them under ``removed``; their rows stay until :mod:`skillmotion_io.library.compact`
rewrites the partitions (a compacted partition's rows live at the path its ``array``
names).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import zarr
import zarr.storage

from skillmotion_io.atomic import write_bytes_atomic
from skillmotion_io.core.errors import LibraryError
from skillmotion_io.core.findings import Report
from skillmotion_io.core.raw import RawAsset
from skillmotion_io.library.index import IndexEntry, Partition, default_array_path
from skillmotion_io.library.locks import reader_lock
from skillmotion_io.library.profiles import ProfileRecord, append_profiles
from skillmotion_io.library.resident import parsing, released
from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.version import FORMAT_VERSION, FormatVersion, compatibility

INDEX_FILE = "index.json"
LIBRARY_SUFFIX = ".skm-lib"
GROUP_KEY = "skillmotion_library"
CHUNK_ROWS = 512
KIND = "skillmotion-library"


def is_library(path: str | Path) -> bool:
    p = Path(path)
    return p.is_dir() and ((p / INDEX_FILE).is_file() or p.name.endswith(LIBRARY_SUFFIX))


def _layout(asset: SkillAsset) -> tuple[str, dict[str, tuple[int, int]]]:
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


def _rows(asset: SkillAsset) -> np.ndarray:
    traj = asset.trajectory
    T = traj.num_frames
    return np.concatenate([np.asarray(a).reshape(T, -1) for a in traj.arrays().values()], axis=1)


class Library:
    """A library store opened for reading (``mode='r'``) or appending (``mode='a'``)."""

    def __init__(self, path: str | Path, *, mode: str = "r") -> None:
        self.path = Path(path)
        self.mode = mode
        self._lock_fh: Any = None
        self._reader_fd: int | None = None
        self._resident = False  # its parsed index is kept out of the garbage collector's generations
        if mode == "a":
            self._refuse_foreign()
            self.path.mkdir(parents=True, exist_ok=True)
            self._lock_fh = open(self.path / ".lock", "w")
            fcntl.flock(self._lock_fh, fcntl.LOCK_EX)
            self._create_if_missing()  # under the lock: two writers creating one library make it once
        elif not is_library(self.path):
            raise LibraryError("not a SkillMotion library (no index.json)", path=self.path, code="SKM601")
        else:
            self._reader_fd = reader_lock(self.path)
        try:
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
        if getattr(self, "_resident", False):
            self._resident = False
            released()

    def __del__(self) -> None:  # a reader nobody closed must not hold back compaction for ever
        self.close()

    def _refuse_foreign(self) -> None:
        """A library is created only where nothing else is: a missing or empty directory (or our own start)."""
        if self.path.exists() and not self.path.is_dir():
            raise LibraryError("exists and is not a directory: cannot hold a library", path=self.path,
                               code="SKM601")
        if not self.path.is_dir() or (self.path / INDEX_FILE).is_file():
            return
        other = sorted(p.name for p in self.path.iterdir()
                       if p.name not in (".lock", "zarr.json") and not p.name.startswith(f".{INDEX_FILE}.tmp-"))
        if other:
            raise LibraryError(f"not a SkillMotion library (no index.json) and not empty ({', '.join(other[:3])}"
                               f"{' ...' if len(other) > 3 else ''}): refusing to create a library over it",
                               path=self.path, code="SKM601")

    def _create_if_missing(self) -> None:
        if (self.path / INDEX_FILE).is_file():
            return
        self._refuse_foreign()  # again, under the lock
        if not (self.path / "zarr.json").is_file():  # never overwrite=True: it deletes the directory's content
            zarr.create_group(zarr.storage.LocalStore(self.path), zarr_format=3,
                              attributes={GROUP_KEY: {"format_version": FORMAT_VERSION, "kind": KIND}})
        self._write_index({"format_version": FORMAT_VERSION, "kind": KIND, "generation": 0,
                           "partitions": {}, "assets": []})

    def _load_index(self) -> None:
        self._resident = True
        with parsing():
            self._parse_index()

    def _parse_index(self) -> None:
        index_path = self.path / INDEX_FILE
        try:
            doc = orjson.loads(index_path.read_bytes())
        except (OSError, orjson.JSONDecodeError) as exc:
            raise LibraryError(f"index.json unreadable: {exc}", path=index_path, code="SKM601") from exc
        version = FormatVersion.parse(doc.get("format_version"))
        if doc.get("kind") != KIND or version is None:
            raise LibraryError("index.json is not a SkillMotion library index", path=index_path, code="SKM601")
        if compatibility(version) == "unsupported-major":
            raise LibraryError(f"library format {version} has an unsupported MAJOR version",
                               path=index_path, code="SKM202")
        self.generation = int(doc.get("generation", 0))
        self.removed: list[dict[str, Any]] = list(doc.get("removed", []))
        try:
            self.partitions = {pid: Partition.from_dict(pid, p) for pid, p in doc["partitions"].items()}
        except LibraryError as exc:
            raise LibraryError(exc.message, path=index_path, code=exc.code, field=exc.field) from None
        self.entries: dict[str, IndexEntry] = {}
        for a in doc["assets"]:
            self.entries[a["id"]] = IndexEntry(id=a["id"], partition=a["partition"], offset=int(a["offset"]),
                                               length=int(a["length"]), metadata=a["metadata"],
                                               profile=ProfileRecord.from_dict(a.get("profile")))

    def _write_index(self, doc: dict[str, Any]) -> None:
        write_bytes_atomic(self.path / INDEX_FILE, orjson.dumps(doc), fsync=True)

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

    def _frames(self, pid: str) -> zarr.Array:
        arr = self._arrays.get(pid)
        if arr is None:
            part = self.partitions.get(pid)
            path = part.array_path if part is not None else default_array_path(pid)
            arr = zarr.open_array(self._store, path=path, mode="r" if self.mode == "r" else "r+")
            self._arrays[pid] = arr
        return arr

    def _split(self, e: IndexEntry, rows: np.ndarray) -> dict[str, np.ndarray]:
        """An asset's packed rows back into its named arrays."""
        part = self.partitions[e.partition]
        traj = e.metadata["trajectory"]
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
        return SkillAsset.from_parts(meta, arrays)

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
                    out[e.id] = SkillAsset.from_parts(e.metadata, self._split(e, rows))
            else:
                for e in entries:
                    out[e.id] = self.get(e.id)
        return [out[aid] for aid in ids]

    def __iter__(self) -> Iterator[SkillAsset]:
        for asset_id in self.entries:
            yield self.get(asset_id)

    def query(self, *, label: str | None = None, status: str | None = None,
              predicate: Callable[[IndexEntry], bool] | None = None) -> list[IndexEntry]:
        """Entries whose label or alias equals ``label`` (case-insensitive) and status matches."""
        out = []
        for e in self.entries.values():
            sem = e.metadata["semantic"]
            if label is not None and label.lower() not in {sem["label"].lower(), *(a.lower() for a in sem["aliases"])}:
                continue
            if status is not None and e.status != status:
                continue
            if predicate is not None and not predicate(e):
                continue
            out.append(e)
        return out

    # -- writing ---------------------------------------------------------------------
    def add(self, asset: SkillAsset, *, replace: bool = False) -> None:
        self.add_many([asset], replace=replace)

    def add_many(self, assets: Iterable[SkillAsset], *, replace: bool = False) -> int:
        """Append assets in one commit; returns how many were added.

        An id already present is replaced when ``replace``; otherwise it is skipped when
        its content checksum is unchanged (so reruns are idempotent) and an error when not.
        """
        if self.mode != "a":
            raise LibraryError("library opened read-only", path=self.path, code="SKM601")
        pending: dict[str, list[tuple[SkillAsset, np.ndarray]]] = {}
        layouts: dict[str, dict[str, tuple[int, int]]] = {}
        staged_ids: set[str] = set()
        for asset in assets:
            old = self.entries.get(asset.id)
            if asset.id in staged_ids:
                raise LibraryError(f"asset id {asset.id!r} given twice in one write", path=self.path,
                                   code="SKM601")
            if old is not None and not replace:
                if old.metadata["trajectory"].get("content_sha256") == asset.trajectory.content_sha256():
                    continue
                raise LibraryError(f"asset {asset.id!r} already exists with other content "
                                       "(pass replace=True to overwrite)", path=self.path, code="SKM601")
            pid, columns = _layout(asset)
            known = self.partitions.get(pid)
            if known is not None and known.columns != columns:
                raise LibraryError(f"asset {asset.id!r} does not fit partition {pid}", path=self.path,
                                   code="SKM601")
            layouts[pid] = columns
            pending.setdefault(pid, []).append((asset, _rows(asset)))
            staged_ids.add(asset.id)
        if not pending:
            return 0
        new_entries = dict(self.entries)
        new_parts = dict(self.partitions)
        for pid, items in pending.items():
            block = np.concatenate([rows for _, rows in items], axis=0)
            part = new_parts.get(pid)
            start = part.num_rows if part else 0
            frames = self._ensure_frames(pid, block.shape[1], block.dtype, start + block.shape[0])
            frames[start:start + block.shape[0]] = block
            profiles, records = append_profiles(self, pid, [asset for asset, _ in items],
                                                part.profiles if part else None)
            offset = start
            for asset, rows in items:
                new_entries.pop(asset.id, None)
                new_entries[asset.id] = IndexEntry(id=asset.id, partition=pid, offset=offset, length=rows.shape[0],
                                                   metadata=asset.to_metadata(), profile=records[asset.id])
                offset += rows.shape[0]
            new_parts[pid] = Partition(pid=pid, dtype=str(block.dtype), columns=layouts[pid], num_rows=offset,
                                       array=part.array if part else None, profiles=profiles)
        self._commit(new_parts, new_entries)
        return sum(len(v) for v in pending.values())

    def remove(self, asset_ids: Iterable[str], *, missing_ok: bool = True) -> int:
        """Drop assets in one commit, recorded under the index's ``removed``; returns how many.

        Their rows stay until the library is compacted. Unknown ids are ignored, or with
        ``missing_ok=False`` an SKM602 error before anything changes.
        """
        if self.mode != "a":
            raise LibraryError("library opened read-only", path=self.path, code="SKM601")
        ids = list(dict.fromkeys(asset_ids))
        unknown = [i for i in ids if i not in self.entries]
        if unknown and not missing_ok:
            raise LibraryError(f"no asset {', '.join(map(repr, unknown))} in the library{self._similar(unknown[0])}; "
                               "nothing removed", path=self.path, code="SKM602", field="id")
        new_entries = dict(self.entries)
        gone = [new_entries.pop(i) for i in ids if i in new_entries]
        if gone:
            records = [{"id": e.id, "partition": e.partition, "offset": e.offset, "length": e.length,
                        "generation": self.generation + 1} for e in gone]
            self._commit(dict(self.partitions), new_entries, removed=self.removed + records)
        return len(gone)

    def _ensure_frames(self, pid: str, width: int, dtype: np.dtype, rows: int) -> zarr.Array:
        path = default_array_path(pid)
        if pid not in self.partitions and pid not in self._arrays:
            arr = zarr.create_array(self._store, name=path, shape=(rows, width), dtype=dtype,
                                    chunks=(CHUNK_ROWS, width), zarr_format=3, overwrite=True)
            self._arrays[pid] = arr
            return arr
        arr = self._frames(pid)
        if arr.shape[0] < rows:
            arr.resize((rows, width))
        return arr

    def _commit(self, parts: dict[str, Partition], entries: dict[str, IndexEntry], *,
                removed: list[dict[str, Any]] | None = None) -> None:
        """Replace the index (the commit point); ``removed`` replaces the removal records."""
        removed = self.removed if removed is None else removed
        doc: dict[str, Any] = {"format_version": FORMAT_VERSION, "kind": KIND, "generation": self.generation + 1,
                               "partitions": {pid: p.to_dict() for pid, p in parts.items()},
                               "assets": [e.to_dict() for e in entries.values()]}
        if removed:
            doc["removed"] = removed
        self._write_index(doc)
        self.generation += 1
        self.partitions, self.entries, self.removed = parts, entries, removed


def open_library(path: str | Path, mode: str = "r") -> Library:
    return Library(path, mode=mode)


def validate_library(path: str | Path, run_layers: Callable[[RawAsset], Report]) -> list[Report]:
    """One report per asset (path ``LIB#id``), or one SKM601 report when the store is broken."""
    try:
        lib = Library(path, mode="r")
    except LibraryError as exc:
        report = Report(path=str(path))
        report.add(exc.code if exc.code in ("SKM601", "SKM202") else "SKM601", INDEX_FILE, exc.message)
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

