"""Migrating a format-0.2 library (one ``index.json``) to format 0.3 (a commit log over Parquet), losslessly.

The partition arrays are kept as they are; only the index is rewritten: every asset's metadata
document into one metadata file, every entry into one checkpoint, the embodiment fields into
one record per partition, and then the first commit record, the commit point. The old
``index.json`` is removed only after the migrated library has been read back and every asset's
content checksum and metadata checksum found equal to the old index's. A kill at any moment
leaves the 0.2 library (no record yet) or the 0.3 one (a record; a leftover ``index.json`` is
ignored by readers and removed by the next upgrade).
"""

from __future__ import annotations

import fcntl
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skillmotion_io.core.errors import LibraryError
from skillmotion_io.core.records import JsonRecord
from skillmotion_io.library import snapshot
from skillmotion_io.library.embodiment import shared_fields
from skillmotion_io.library.legacy import INDEX_FILE, read_legacy
from skillmotion_io.library.store import Library, is_library
from skillmotion_io.library.table import metadata_sha256


@dataclass
class UpgradeResult(JsonRecord, coerce=False):
    library: str
    format_before: str
    format_after: str
    assets: int
    checksums_equal: int  # assets whose content and metadata checksums read back equal
    index_bytes_before: int
    index_bytes_after: int
    seconds: float


def _index_bytes(path: Path) -> int:
    files = [path / INDEX_FILE] if (path / INDEX_FILE).is_file() else []
    for folder in ("index", snapshot.META_DIR):
        files += [p for p in (path / folder).rglob("*") if p.is_file()] if (path / folder).is_dir() else []
    return sum(p.stat().st_size for p in files)


def upgrade_library(path: str | Path) -> UpgradeResult:
    """Migrate the library at ``path`` to format 0.3 under its writer lock (a 0.3 library is left as it is)."""
    started = time.perf_counter()
    root = Path(path)
    if not is_library(root) or not ((root / INDEX_FILE).is_file() or snapshot.has_log(root)):
        raise LibraryError("not a SkillMotion library (no index)", path=root, code="SKM601")
    with open(root / ".lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if snapshot.has_log(root):
            with Library(root) as lib:
                n = len(lib)
            (root / INDEX_FILE).unlink(missing_ok=True)  # left by an upgrade killed after its commit
            return UpgradeResult(library=str(root), format_before=snapshot.LIBRARY_FORMAT,
                                 format_after=snapshot.LIBRARY_FORMAT, assets=n, checksums_equal=n,
                                 index_bytes_before=_index_bytes(root), index_bytes_after=_index_bytes(root),
                                 seconds=round(time.perf_counter() - started, 3))
        old = read_legacy(root)
        before = _index_bytes(root)
        expected = {aid: (e.content_sha256, metadata_sha256(e.metadata)) for aid, e in old.entries.items()}
        parts = {}
        for pid, part in old.partitions.items():
            first = next((e for e in old.entries.values() if e.partition == pid), None)
            shared = shared_fields(first.metadata["trajectory"]) if first is not None else {}
            parts[pid] = type(part)(**{**part.__dict__, "shared": shared})
        _commit_first(root, old, parts)
        try:
            equal = _verify(root, expected)
        except BaseException:
            (root / snapshot.record_name(old.generation + 1)).unlink(missing_ok=True)  # back to the 0.2 index
            raise
        (root / INDEX_FILE).unlink()
    return UpgradeResult(library=str(root), format_before=old.format_version, format_after=snapshot.LIBRARY_FORMAT,
                         assets=len(expected), checksums_equal=equal, index_bytes_before=before,
                         index_bytes_after=_index_bytes(root), seconds=round(time.perf_counter() - started, 3))


def _commit_first(root: Path, old: Any, parts: dict[str, Any]) -> None:
    """The whole 0.2 index as the first 0.3 snapshot (generation: the old one's next)."""
    from skillmotion_io.library.commit import _write_checkpoint
    from skillmotion_io.library.entries import EntryMap

    generation = old.generation + 1
    snapshot.remove_uncommitted(root, old.generation)
    for pid, p in parts.items():
        snapshot.write_shared(root, pid, p.shared)
    holder = _Writer(root, parts)
    entries = EntryMap(None, lambda row: lambda: {}, overlay=dict(old.entries))
    base = _write_checkpoint(holder, generation, entries, old.removed, restamp=True)  # type: ignore[arg-type]
    snapshot.commit_record(root, generation, base=base, chunks=(), partitions=parts, assets=len(old.entries))


@dataclass
class _Writer:
    """What writing a checkpoint needs of a library: its path and partitions."""

    path: Path
    partitions: dict[str, Any]


def _verify(root: Path, expected: dict[str, tuple[str | None, str]]) -> int:
    """How many assets read back with equal checksums; any difference is an error (index.json is kept)."""
    with Library(root) as lib:
        got = {aid: (e.content_sha256, metadata_sha256(e.metadata)) for aid, e in lib.entries.items()}
        for aid in list(expected)[:: max(1, len(expected) // 64)]:  # frames of a sample, against their checksum
            if lib.get(aid).trajectory.content_sha256() != expected[aid][0]:
                raise LibraryError(f"asset {aid!r} reads back with another content checksum after the upgrade",
                                   path=root, code="SKM601")
    if got != expected:
        differ = sorted(set(got) ^ set(expected) | {a for a in got if got.get(a) != expected.get(a)})
        raise LibraryError(f"{len(differ)} assets differ after the upgrade (e.g. {differ[0]!r})", path=root,
                           code="SKM601")
    return len(got)
