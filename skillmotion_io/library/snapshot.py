"""A format-0.3 library's commit log: snapshots read from it, commits appended to it (SPEC.md section 8.3).

    LIB.skm-lib/index/log/<generation>.json     commit records (20 digits), one per commit: the commit points
    LIB.skm-lib/index/chunks/<g>-<token>.parquet the index rows a commit added (assets and removal records)
    LIB.skm-lib/index/checkpoints/<g>-<token>.parquet every live row and removal record at generation g
    LIB.skm-lib/index/partitions/<pid>.json     a partition's embodiment-level fields, written once
    LIB.skm-lib/meta/<g>-<token>.parquet        the full metadata documents of the assets a commit added

A commit writes its chunk (and its metadata file, and every 32nd commit a checkpoint), makes them
durable, and then creates its record under a name no other record has (``link``: it fails
rather than replace one). The record names the checkpoint the snapshot starts from and the
chunks after it, in order, with the partitions' row counts: it alone defines the snapshot.
Adding k assets therefore writes O(k) bytes and a record of a few kilobytes. A reader takes
the newest record that parses (a torn one, left by a copy or a file system without atomic
writes, is passed over) and reads only the files it names, which are never changed after
they are written; files of a killed commit are named by no record and are deleted by the next
writer.
"""

from __future__ import annotations

import os
import re
import secrets
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import orjson
import pyarrow as pa

from skillmotion_io.atomic import atomic_file, write_bytes_atomic
from skillmotion_io.core.errors import LibraryError
from skillmotion_io.library.index import Partition
from skillmotion_io.library.table import SCHEMA, read_rows

LIBRARY_FORMAT = "0.3"
KIND = "skillmotion-library"
LOG_DIR = "index/log"
CHUNK_DIR = "index/chunks"
CHECKPOINT_DIR = "index/checkpoints"
PARTITION_DIR = "index/partitions"
META_DIR = "meta"
CHECKPOINT_EVERY = 32  # chunks after a checkpoint before the next commit writes a new one
RECORD = re.compile(r"^(\d{20})\.json$")
DATA_FILE = re.compile(r"^(\d+)-[0-9a-f]+\.parquet$")


@dataclass(frozen=True)
class Record:
    """One commit record: the snapshot at ``generation``."""

    generation: int
    base: str | None  # the checkpoint the snapshot starts from
    chunks: tuple[str, ...]  # chunks after it, in commit order
    partitions: dict[str, Partition]
    assets: int
    doc: dict[str, Any] = field(repr=False, compare=False, default_factory=dict)


def record_name(generation: int) -> str:
    return f"{LOG_DIR}/{generation:020d}.json"


def has_log(path: Path) -> bool:
    return (path / LOG_DIR).is_dir()


def _shared(path: Path, pid: str) -> dict[str, Any]:
    file = path / PARTITION_DIR / f"{pid}.json"
    try:
        doc = orjson.loads(file.read_bytes())
    except (OSError, orjson.JSONDecodeError) as exc:
        raise LibraryError(f"partition {pid}: embodiment record unreadable ({exc})", path=file, code="SKM601",
                           field=f"partitions.{pid}") from None
    if not isinstance(doc, dict):
        raise LibraryError(f"partition {pid}: embodiment record is not an object", path=file, code="SKM601")
    return doc


def parse_record(path: Path, doc: Any, name: str) -> Record:
    """A commit record checked for shape: SKM601 naming the field, never an internal error."""
    where = path / name

    def bad(what: str, fld: str) -> LibraryError:
        return LibraryError(f"commit record {what}", path=where, code="SKM601", field=fld)

    if not isinstance(doc, dict) or doc.get("kind") != KIND:
        raise bad("is not a SkillMotion library commit record", "kind")
    gen = doc.get("generation")
    if not isinstance(gen, int) or isinstance(gen, bool) or gen < 1:
        raise bad(f"generation {gen!r} is not a positive integer", "generation")
    base, chunks, parts = doc.get("base"), doc.get("chunks"), doc.get("partitions")
    if base is not None and not (isinstance(base, str) and base.startswith(f"{CHECKPOINT_DIR}/")):
        raise bad(f"base {base!r} is not under {CHECKPOINT_DIR}/", "base")
    if not isinstance(chunks, list) or not all(isinstance(c, str) and c.startswith(f"{CHUNK_DIR}/") for c in chunks):
        raise bad(f"chunks must be a list of files under {CHUNK_DIR}/", "chunks")
    if not isinstance(parts, dict):
        raise bad("partitions must be an object", "partitions")
    partitions = {}
    for pid, p in parts.items():
        if not re.fullmatch(r"[0-9a-f]{12}", str(pid)):
            raise bad(f"partition id {pid!r} is not 12 hex digits", f"partitions.{pid}")
        try:
            partitions[pid] = Partition.from_dict(pid, p, _shared(path, pid))
        except LibraryError as exc:
            raise LibraryError(exc.message, path=exc.path or where, code="SKM601", field=exc.field) from None
    return Record(generation=gen, base=base, chunks=tuple(chunks), partitions=partitions,
                  assets=int(doc.get("assets") or 0), doc=doc)


def latest_record(path: Path) -> Record:
    """The newest commit record that parses: the snapshot a reader sees."""
    log = path / LOG_DIR
    try:
        names = sorted((n for n in os.listdir(log) if RECORD.match(n)), reverse=True)
    except OSError as exc:
        raise LibraryError(f"commit log unreadable: {exc}", path=log, code="SKM601") from None
    for name in names:
        try:
            doc = orjson.loads((log / name).read_bytes())
        except (OSError, orjson.JSONDecodeError):
            continue  # a torn record: the commit before it is the snapshot
        return parse_record(path, doc, f"{LOG_DIR}/{name}")
    raise LibraryError("the commit log holds no readable record", path=log, code="SKM601")


def read_snapshot_rows(path: Path, record: Record) -> tuple[pa.Table, list[dict[str, Any]]]:
    """The live rows of ``record`` (one per id, unique) and its removal records."""
    tables = []
    for name in ([record.base] if record.base else []) + list(record.chunks):
        try:
            tables.append(read_rows(path / name))
        except Exception as exc:  # noqa: BLE001 - any damage to a named chunk: the snapshot cannot be read
            raise LibraryError(f"index chunk {name} unreadable ({type(exc).__name__}: {exc})", path=path / name,
                               code="SKM601", field="chunks") from None
    table = pa.concat_tables(tables) if tables else SCHEMA.empty_table()
    ids = table.column("id").to_pylist()
    last = {aid: i for i, aid in enumerate(ids)}
    removed_flags = table.column("removed").to_pylist()
    tombstones = [i for i in last.values() if removed_flags[i]]
    if len(last) == len(ids) and not tombstones:
        return table, []
    keep = sorted(i for i in last.values() if not removed_flags[i])
    removed = [{"id": r["id"], "partition": r["partition"], "offset": r["offset"], "length": r["length"],
                "generation": r["generation"]} for r in table.take(pa.array(sorted(tombstones), pa.int64())).to_pylist()]
    return table.take(pa.array(keep, pa.int64())), removed


def write_shared(path: Path, pid: str, shared: dict[str, Any]) -> None:
    file = path / PARTITION_DIR / f"{pid}.json"
    if not file.is_file():
        write_bytes_atomic(file, orjson.dumps(shared), fsync=True)


def new_name(directory: str, generation: int) -> str:
    return f"{directory}/{generation}-{secrets.token_hex(4)}.parquet"


def commit_record(path: Path, generation: int, *, base: str | None, chunks: Iterable[str],
                  partitions: dict[str, Partition], assets: int) -> None:
    """Create the record of ``generation``: the commit point. Fails (SKM601) if it exists."""
    doc = {"format_version": LIBRARY_FORMAT, "kind": KIND, "generation": generation, "base": base,
           "chunks": list(chunks), "assets": assets, "committed": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "partitions": {pid: p.to_dict() for pid, p in partitions.items()}}
    final = path / record_name(generation)
    final.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(final.with_name(f".{final.name}"), fsync=True) as tmp:
        tmp.write_bytes(orjson.dumps(doc))
        try:
            os.link(tmp, final)  # never replaces a record: a second writer of this generation fails here
        except FileExistsError:
            raise LibraryError(f"generation {generation} was committed by another writer", path=final,
                               code="SKM601") from None
    final.with_name(f".{final.name}").unlink(missing_ok=True)
    fd = os.open(final.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def remove_uncommitted(path: Path, generation: int) -> list[str]:
    """Delete what commits after ``generation`` left (killed before their record): files no record names.

    Called by a writer, under the writer lock, before it commits."""
    gone = []
    for directory in (CHUNK_DIR, CHECKPOINT_DIR, META_DIR):
        folder = path / directory
        for f in folder.iterdir() if folder.is_dir() else ():
            m = DATA_FILE.match(f.name)
            if (m and int(m.group(1)) > generation) or f.name.startswith("."):
                f.unlink(missing_ok=True)
                gone.append(f"{directory}/{f.name}")
    log = path / LOG_DIR
    for f in log.iterdir() if log.is_dir() else ():
        m = RECORD.match(f.name)
        if (m and int(m.group(1)) > generation) or f.name.startswith("."):  # torn records, temporaries
            f.unlink(missing_ok=True)
            gone.append(f"{LOG_DIR}/{f.name}")
    return gone


def superseded(path: Path, record: Record, meta_files: set[str]) -> list[Path]:
    """Index files the snapshot of ``record`` does not need (older records, chunks, checkpoints, metadata)."""
    named = set(record.chunks) | ({record.base} if record.base else set()) | meta_files
    out = []
    for directory in (CHUNK_DIR, CHECKPOINT_DIR, META_DIR):
        folder = path / directory
        for f in sorted(folder.iterdir()) if folder.is_dir() else ():
            m = DATA_FILE.match(f.name)
            if m and int(m.group(1)) <= record.generation and f"{directory}/{f.name}" not in named:
                out.append(f)
    log = path / LOG_DIR
    for f in sorted(log.iterdir()) if log.is_dir() else ():
        m = RECORD.match(f.name)
        if m and int(m.group(1)) < record.generation:
            out.append(f)
    return out
