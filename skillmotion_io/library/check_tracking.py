"""More trackers' physical-trackability evidence for the assets a library already holds.

A library gated with one tracker (``convert --check-tracking twist2``) carries no evidence for the
other trackers a composer may route a skill to, and reconverting it would redo everything else. This
runs each named tracker's check (the gate's own, reached through the ``skillmotion.trackability``
entry points) on every asset that has no evidence from that tracker, appends the evidence and lets
the gate's rule decide the status again (:func:`skillmotion_io.ingest.admission.add_trackability`): an asset
every tracker failed is quarantined, one that a new tracker passes is admitted.

Only index metadata changes: frames and boundary profiles stay as they are (a profile depends on the
frames and the entry candidates, neither touched), so every commit is one index commit of the
changed rows, under the library's writer lock. In place, results are committed every
``COMMIT_EVERY`` assets (an interrupted run keeps them and a rerun skips them); with ``out``, the
library is copied into a directory beside ``out`` that takes its place in one rename at the end, and
the source is only read.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from functools import partial
from pathlib import Path
from typing import Any

from skillmotion_io.atomic import atomic_directory
from skillmotion_io.core.errors import LibraryError, UsageError
from skillmotion_io.core.records import JsonRecord
from skillmotion_io.executor import batch_size_for, make_executor, map_batched
from skillmotion_io.ingest.admission import (
    TrackabilityResult,
    add_trackability,
    cached_trackability_check,
    check_all,
    known_trackability_names,
    passed_validation,
    trackers_with_evidence,
)
from skillmotion_io.ingest.robustness import (
    RobustnessSpec,
    cached_robustness_check,
    trackers_with_robustness,
    validate_spec,
)
from skillmotion_io.library.batch import BATCH_MOST
from skillmotion_io.library.compact import fsync_tree
from skillmotion_io.library.locks import writers_held_off
from skillmotion_io.library.store import INDEX_FILE, IndexEntry, Library
from skillmotion_io.model import Admission, ExitFeasibility
from skillmotion_io.motion.standing import STANDING_CONVERTER, STANDING_ID

COMMIT_EVERY = 128  # assets per index commit in place: what an interrupted run keeps

Item = tuple[str, tuple[str, ...]]  # an asset id and the trackers it still needs


@dataclass
class TrackerCounts:
    """One tracker's tally: assets checked (passed + warned + failed) and selected assets not checked."""

    checked: int = 0
    passed: int = 0
    warned: int = 0
    failed: int = 0
    skipped: int = 0


@dataclass
class CheckTrackingResult(JsonRecord, coerce=False):
    library: str
    out: str | None  # where the result was written (None: in place)
    trackers: list[str]
    assets: int  # selected by the id glob
    counts: dict[str, TrackerCounts]
    not_checked: dict[str, int]  # selected assets no tracker may check, by why: standing, not_gated, invalid
    changed: list[dict[str, str]] = field(default_factory=list)  # id, before, after
    exit_feasibility_recorded: int = 0  # assets that had none and got one
    conditions: str = "nominal"  # a perturbation profile: robustness evidence (SPEC.md 7.2) was added instead
    draws: int = 0  # ... with this many draws per asset and tracker
    generation_before: int = 0
    generation: int = 0
    seconds: float = 0.0



@dataclass(frozen=True)
class Checked:
    """What the checks gave one asset: the results by tracker, and the admission and exit they lead to."""

    id: str
    results: dict[str, TrackabilityResult]
    admission: Admission
    feasibility: ExitFeasibility | None  # newly recorded (None: the exit stays as it was)


def check_library_tracking(path: str | Path, trackers: str, *, ids: str | None = None, out: str | Path | None = None,
                           workers: int | None = None, scheduler: str | None = None,
                           conditions: str = "nominal", draws: int = 4,
                           on_start: Callable[[int], None] | None = None,
                           on_done: Callable[[Checked], None] | None = None) -> CheckTrackingResult:
    """Add the evidence of each tracker in ``trackers`` (``holosoma-wbt-ppo,holosoma-loco``) to the assets of
    the library at ``path`` whose id matches the ``ids`` glob, in place or into the new library ``out``.

    With ``conditions`` a perturbation profile (``sim2real``) the evidence added is each tracker's robustness
    under ``draws`` draws of it (SPEC.md section 7.2), for the assets that have none for it; admission
    statuses and exits stay as they are.

    An unknown tracker is a usage error and an unreadable library its usual error, both before any work.
    ``on_start`` gets the number of assets to check, ``on_done`` each one's outcome.
    """
    started = time.perf_counter()
    names = known_trackability_names(trackers)
    if conditions != "nominal":  # the profile and the draws, before any work (the same for every tracker)
        validate_spec(RobustnessSpec(names[0], conditions, draws))
    path = Path(path)
    Library(path).close()  # a path that is not a library: its usual error (opening to write would create one)
    if out is None:
        with Library(path, mode="a") as lib:
            result = _check(lib, names, conditions, draws, ids, workers, scheduler, on_start, on_done,
                            commit_every=COMMIT_EVERY)
    else:
        target = _new_library_path(path, Path(out))
        with atomic_directory(target) as tmp:
            _copy_library(path, tmp)
            with Library(tmp, mode="a") as lib:
                result = _check(lib, names, conditions, draws, ids, workers, scheduler, on_start, on_done,
                                commit_every=None)
            fsync_tree(tmp)
        result.out = str(target)
    result.library = str(path)
    result.seconds = round(time.perf_counter() - started, 3)
    return result


def _new_library_path(source: Path, out: Path) -> Path:
    """``out`` when nothing is there yet (or an empty directory): never written over, never the source."""
    if out.exists() and out.resolve() == source.resolve():
        raise UsageError("--out names the library itself: leave --out away to add the evidence in place",
                         path=out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise LibraryError("exists and is not an empty directory: refusing to write a library over it",
                           path=out, code="SKM601")
    return out


def _copy_library(source: Path, dest: Path) -> None:
    """Every file of ``source`` into ``dest``, with no writer committing meanwhile and no array deleted under
    the copy (a compaction leaves arrays alone while a reader has the library open)."""
    with Library(source), writers_held_off(source):
        shutil.copytree(source, dest, dirs_exist_ok=True,
                        ignore=shutil.ignore_patterns(".lock", f".{INDEX_FILE}.tmp-*"))


def _check(lib: Library, names: tuple[str, ...], conditions: str, draws: int, ids: str | None,
           workers: int | None, scheduler: str | None,
           on_start: Callable[[int], None] | None, on_done: Callable[[Checked], None] | None, *,
           commit_every: int | None) -> CheckTrackingResult:
    selected = [e for e in lib.entries.values() if ids is None or fnmatchcase(e.id, ids)]
    if ids is not None and not selected:
        raise LibraryError(f"no asset id matches {ids!r}", path=lib.path, code="SKM602", field="id")
    items, not_checked = plan(selected, names, conditions)
    result = CheckTrackingResult(library=str(lib.path), out=None, trackers=list(names), assets=len(selected),
                                 counts={n: TrackerCounts() for n in names}, not_checked=not_checked,
                                 generation_before=lib.generation, conditions=conditions,
                                 draws=draws if conditions != "nominal" else 0)
    pending: list[Checked] = []

    def done(c: Checked) -> None:
        _tally(result, lib.entries[c.id], c)
        pending.append(c)
        if commit_every is not None and len(pending) >= commit_every:
            _commit(lib, pending)
            pending.clear()
        if on_done:
            on_done(c)

    if on_start:
        on_start(len(items))
    n = workers if len(items) > 1 or scheduler else 1
    with make_executor(n, scheduler) as executor:
        size = min(BATCH_MOST, batch_size_for(len(items), executor, n, most=BATCH_MOST))
        map_batched(partial(check_batch, library=str(lib.path), conditions=conditions, draws=draws), items, executor,
                    size, on_done=done)
    if pending:
        _commit(lib, pending)
    for counts in result.counts.values():
        counts.skipped = len(selected) - counts.checked
    result.generation = lib.generation
    return result


def plan(entries: list[IndexEntry], names: tuple[str, ...], conditions: str = "nominal"
         ) -> tuple[list[Item], dict[str, int]]:
    """The assets to check with the trackers each lacks evidence from (robustness evidence under ``conditions``
    when it is a perturbation profile), and how many no tracker may check, by why: the standing asset (it is
    the composer's bridge, not a skill), never gated, or quarantined by validation (the gate runs no tracker on
    those; no tracker could admit them)."""
    items: list[Item] = []
    not_checked = {"standing": 0, "not_gated": 0, "invalid": 0}
    for e in entries:
        adm = Admission.from_dict(e.metadata["execution"]["admission"])
        if e.id == STANDING_ID or e.metadata["semantic"]["provenance"].get("converter") == STANDING_CONVERTER:
            not_checked["standing"] += 1
        elif not passed_validation(adm):
            not_checked["not_gated" if adm.status == "pending" else "invalid"] += 1
        else:
            have = trackers_with_evidence(adm) if conditions == "nominal" else trackers_with_robustness(adm, conditions)
            need = tuple(n for n in names if n not in have)
            if need:
                items.append((e.id, need))
    return items, not_checked


def check_batch(items: list[Item], *, library: str, conditions: str = "nominal", draws: int = 0) -> list[Checked]:
    """A worker's batch: its assets read in one pass, each tracker's check (its robustness check under
    ``draws`` draws of ``conditions``, when those are a perturbation profile) run on those lacking it as one
    lockstep batch (the check is built once per process), and each asset's new admission decided."""
    with Library(library) as lib:
        assets = dict(zip((aid for aid, _ in items), lib.get_many(aid for aid, _ in items)))
    results: dict[str, dict[str, TrackabilityResult]] = {aid: {} for aid, _ in items}
    for name in dict.fromkeys(n for _, need in items for n in need):
        todo = [aid for aid, need in items if name in need]
        check = cached_trackability_check(name) if conditions == "nominal" else \
            cached_robustness_check(RobustnessSpec(name, conditions, draws))
        for aid, r in zip(todo, check_all(check, [assets[a] for a in todo])):
            results[aid][name] = r
    out = []
    for aid, need in items:
        asset = assets[aid]
        after = add_trackability(asset, [results[aid][n] for n in need])
        feasibility = after.boundary.exit.feasibility
        out.append(Checked(id=aid, results=results[aid], admission=after.execution.admission,
                           feasibility=feasibility if feasibility != asset.boundary.exit.feasibility else None))
    return out


def _tally(result: CheckTrackingResult, entry: IndexEntry, c: Checked) -> None:
    for name, r in c.results.items():
        counts = result.counts[name]
        counts.checked += 1
        if r.evidence.result == "pass":
            counts.passed += 1
        elif r.evidence.result == "warn":
            counts.warned += 1
        elif r.evidence.result == "fail":
            counts.failed += 1
    if c.admission.status != entry.status:
        result.changed.append({"id": c.id, "before": entry.status, "after": c.admission.status})
    if c.feasibility is not None:
        result.exit_feasibility_recorded += 1


def _commit(lib: Library, checked: list[Checked]) -> None:
    """One index commit with each asset's metadata patched: the stored evidence kept as written, the new
    appended, the status and reasons replaced, the exit feasibility set where it was newly recorded."""
    entries = dict(lib.entries)
    for c in checked:
        e = entries[c.id]
        meta = e.metadata
        stored = meta["execution"]["admission"]
        added = [ev.to_dict() for ev in c.admission.evidence[len(stored.get("evidence", ())):]]
        admission: dict[str, Any] = {**stored, "status": c.admission.status,
                                     "evidence": [*stored.get("evidence", ()), *added]}
        admission.pop("reasons", None)
        if c.admission.reasons:
            admission["reasons"] = list(c.admission.reasons)
        meta = {**meta, "execution": {**meta["execution"], "admission": admission}}
        if c.feasibility is not None:
            boundary = meta["boundary"]
            meta["boundary"] = {**boundary, "exit": {**boundary["exit"], "feasibility": c.feasibility.to_dict()}}
        entries[c.id] = IndexEntry.of(meta, partition=e.partition, offset=e.offset, length=e.length,
                                      profile=e.profile, generation=lib.generation + 1)
    lib._commit(dict(lib.partitions), entries)
