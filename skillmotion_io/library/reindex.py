"""Reindexing: store the boundary profiles a library lacks (written before profiles, stale or damaged).

Each partition with an asset whose profile is missing or unusable gets a new profile array
(``parts/<pid>/profiles-<generation>``): the usable profiles copied, the others computed
from the assets' frames with the function ``add`` uses. Once the arrays are durable the
index is replaced in one rename, the commit point, as in compaction: a kill at any moment
leaves the old index or the new one, and the arrays no committed index names are deleted
afterwards (only while no reader has the library open; else by the next reindex or compaction).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from skillmotion_io.core.errors import LibraryError
from skillmotion_io.core.records import JsonRecord
from skillmotion_io.library.boundary_profiles import (
    ProfileArray,
    ProfileRecord,
    profile_columns,
    profile_of,
    read_profiles,
    rows_sha256,
    to_rows,
    write_rows,
)
from skillmotion_io.library.compact import fsync_tree, remove_strays
from skillmotion_io.library.store import IndexEntry, Library, Partition, is_library
from skillmotion_io.motion.motion_state import CandidateProfile

BATCH = 64  # assets read per call while computing profiles


@dataclass
class ReindexResult(JsonRecord, coerce=False):
    library: str
    generation_before: int
    generation: int
    assets: int
    profiled: int  # profiles computed now
    kept: int  # usable profiles carried over
    missing: int  # of the computed ones: why they were computed
    stale: int
    damaged: int
    partitions_rewritten: list[str] = field(default_factory=list)
    arrays_removed: list[str] = field(default_factory=list)
    arrays_kept: list[str] = field(default_factory=list)  # superseded arrays left while a reader has the library open
    seconds: float = 0.0



def reindex_library(path: str | Path, *, on_asset: Callable[[int, int], None] | None = None) -> ReindexResult:
    """Compute the missing or unusable boundary profiles of the library at ``path`` (holding its writer lock).

    ``on_asset(done, total)`` is called after each computed profile. A library whose every asset
    has a usable profile is left as it is.
    """
    started = time.perf_counter()
    if not is_library(path):  # opening for writing would create one
        raise LibraryError("not a SkillMotion library (no index.json)", path=path, code="SKM601")
    with Library(path, mode="a") as lib:
        read = read_profiles(lib, lib.ids())
        result = ReindexResult(library=str(path), generation_before=lib.generation, generation=lib.generation,
                               assets=len(lib), profiled=0, kept=len(read.profiles), missing=len(read.missing),
                               stale=len(read.stale), damaged=len(read.damaged))
        todo = set(read.unusable)
        if todo:
            generation = lib.generation + 1
            parts = dict(lib.partitions)
            records: dict[str, ProfileRecord] = {}
            done = [0]

            def computed() -> None:
                done[0] += 1
                if on_asset:
                    on_asset(done[0], len(todo))

            for pid in sorted({lib.entries[a].partition for a in todo}):
                parts[pid], kept = _rebuild(lib, pid, read.profiles, todo, generation, computed)
                records.update(kept)
                result.partitions_rewritten.append(pid)
                fsync_tree(lib.path / f"parts/{pid}/profiles-{generation}")
            fsync_tree(lib.path / "parts", files=False)
            entries = {aid: replace(e, profile=records[aid]) if aid in records else e
                       for aid, e in lib.entries.items()}
            lib._commit(parts, entries)
            result.profiled = done[0]
            remove_strays(lib, result)
        result.generation = lib.generation
    result.seconds = round(time.perf_counter() - started, 3)
    return result


def _rebuild(lib: Library, pid: str, usable: dict[str, CandidateProfile], todo: set[str], generation: int,
             computed: Callable[[], None]) -> tuple[Partition, dict[str, ProfileRecord]]:
    """A partition's profile array anew: usable rows copied, the others computed; its records."""
    part = lib.partitions[pid]
    live: list[IndexEntry] = sorted((e for e in lib.entries.values() if e.partition == pid), key=lambda e: e.offset)
    columns = part.profiles.columns if part.profiles is not None else \
        profile_columns(len((part.shared or live[0].metadata["trajectory"])["joint_names"]))
    blocks: dict[str, np.ndarray] = {}
    content = {e.id: str(e.content_sha256) for e in live}  # verified equal
    for e in live:
        if e.id not in todo:
            blocks[e.id] = to_rows(usable[e.id], columns)
    need = [e.id for e in live if e.id in todo]
    for lo in range(0, len(need), BATCH):
        for asset in lib.get_many(need[lo:lo + BATCH]):
            blocks[asset.id] = to_rows(profile_of(asset), columns)
            content[asset.id] = asset.trajectory.content_sha256()  # what the profile was computed from
            computed()
    records, offset, ordered = {}, 0, []
    for e in live:
        block = blocks[e.id]
        records[e.id] = ProfileRecord(offset=offset, count=len(block), content_sha256=content[e.id],
                                      sha256=rows_sha256(block))
        ordered.append(block)
        offset += len(block)
    path = f"parts/{pid}/profiles-{generation}"
    write_rows(lib, path, 0, np.concatenate(ordered), fresh=True)
    return replace(part, profiles=ProfileArray(array=path, num_rows=offset, columns=columns)), records

