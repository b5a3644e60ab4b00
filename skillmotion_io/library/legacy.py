"""Reading a format-0.2 library: one ``index.json`` holding every asset's metadata (and, for tests, vectors
and the benchmark's baseline, the document a 0.2 writer would have left: :func:`legacy_document`).

It is parsed whole and checked for shape: valid JSON of the wrong shape (``[]``, ``null``,
``"assets": "x"``, an entry without ``partition``, ``"generation": "two"``) is an SKM601 error
naming the field, never an internal error. Such a library opens for reading;
``skillmotion library upgrade`` migrates it to format 0.3 (:mod:`skillmotion_io.library.upgrade`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import orjson

from skillmotion_io.core.errors import LibraryError
from skillmotion_io.library.index import IndexEntry, Partition, ProfileRecord
from skillmotion_io.version import FormatVersion, compatibility

INDEX_FILE = "index.json"
KIND = "skillmotion-library"
META_KEYS = ("id", "trajectory", "semantic", "boundary", "execution")


@dataclass(frozen=True)
class LegacyIndex:
    generation: int
    partitions: dict[str, Partition]
    entries: dict[str, IndexEntry]
    removed: list[dict[str, Any]]
    format_version: str


def _bad(path: Path, message: str, fld: str) -> LibraryError:
    return LibraryError(message, path=path, code="SKM601", field=fld)


def _int(value: Any, path: Path, fld: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise _bad(path, f"{fld} must be a non-negative integer, not {value!r}", fld)
    return value


def _entry(a: Any, k: int, partitions: dict[str, Partition], path: Path) -> IndexEntry:
    fld = f"assets[{k}]"
    if not isinstance(a, dict):
        raise _bad(path, f"{fld} is not an object", fld)
    for key in ("id", "partition", "offset", "length", "metadata"):
        if key not in a:
            raise _bad(path, f"{fld} has no {key!r}", f"{fld}.{key}")
    if not isinstance(a["id"], str) or a["partition"] not in partitions:
        raise _bad(path, f"{fld}: id must be a string and partition one of the index's partitions", fld)
    meta = a["metadata"]
    if not isinstance(meta, dict) or any(not isinstance(meta.get(key), dict) for key in META_KEYS[1:]):
        raise _bad(path, f"{fld}.metadata must be an object with {', '.join(META_KEYS[1:])}", f"{fld}.metadata")
    try:
        meta["semantic"]["label"], meta["execution"]["admission"]["status"], meta["trajectory"]["num_frames"]
        return IndexEntry.of(meta, partition=a["partition"], offset=_int(a["offset"], path, f"{fld}.offset"),
                             length=_int(a["length"], path, f"{fld}.length"),
                             profile=ProfileRecord.from_dict(a.get("profile")), checksum=False)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise _bad(path, f"{fld}.metadata malformed ({type(exc).__name__}: {exc})", f"{fld}.metadata") from None


def legacy_document(generation: int, partitions: Mapping[str, Partition], entries: Iterable[IndexEntry],
                    removed: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """The ``index.json`` document a format-0.2 writer would have left for these partitions and entries
    (``removed`` only when given: 0.2 writers before removals existed wrote none)."""
    doc: dict[str, Any] = {"format_version": "0.2", "kind": KIND, "generation": generation,
                           "partitions": {pid: p.to_dict() for pid, p in partitions.items()},
                           "assets": [e.to_dict() for e in entries]}
    if removed is not None:
        doc["removed"] = removed
    return doc


def read_legacy(root: Path) -> LegacyIndex:
    """The parsed and shape-checked 0.2 (or 0.1) index of the library at ``root``."""
    path = root / INDEX_FILE
    try:
        doc = orjson.loads(path.read_bytes())
    except (OSError, orjson.JSONDecodeError) as exc:
        raise LibraryError(f"index.json unreadable: {exc}", path=path, code="SKM601") from exc
    if not isinstance(doc, dict):
        raise _bad(path, f"index.json is a JSON {type(doc).__name__}, not an object", "index")
    version = FormatVersion.parse(doc.get("format_version"))
    if doc.get("kind") != KIND or version is None:
        raise LibraryError("index.json is not a SkillMotion library index", path=path, code="SKM601")
    if compatibility(version) == "unsupported-major":
        raise LibraryError(f"library format {version} has an unsupported MAJOR version", path=path, code="SKM202")
    generation = _int(doc.get("generation", 0), path, "generation")
    removed = doc.get("removed", [])
    if not isinstance(removed, list) or not all(isinstance(r, dict) for r in removed):
        raise _bad(path, "removed must be a list of objects", "removed")
    parts = doc.get("partitions")
    if not isinstance(parts, dict):
        raise _bad(path, "partitions must be an object", "partitions")
    try:
        partitions = {pid: Partition.from_dict(pid, p) for pid, p in parts.items()}
    except LibraryError as exc:
        raise LibraryError(exc.message, path=path, code=exc.code, field=exc.field) from None
    assets = doc.get("assets")
    if not isinstance(assets, list):
        raise _bad(path, f"assets must be a list, not {type(assets).__name__}", "assets")
    entries: dict[str, IndexEntry] = {}
    for k, a in enumerate(assets):
        e = _entry(a, k, partitions, path)
        entries[e.id] = e
    return LegacyIndex(generation=generation, partitions=partitions, entries=entries, removed=list(removed),
                       format_version=str(version))
