"""Converting source files into a library, with the report: the batch behind ``skillmotion convert``.

One task per few files (:func:`skillmotion_io.ingest.convert_job.convert_files`, their pieces gated
together, so the runner's physical check executes them as one lockstep batch) runs in the shared
executor; the caller's process commits results to the library every ``COMMIT_EVERY``
assets (what an interrupted job keeps), merges a further file of a clip already in the
library into the kept asset's provenance unless ``keep_duplicates``, skips files already
converted, and writes the report beside the library. The ``convert`` command and the
application layer (``skillmotion.pipeline``) both call :func:`convert_sources`.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any

from skillmotion_io.assets import robot_model_path
from skillmotion_io.atomic import write_bytes_atomic
from skillmotion_io.core.errors import ConversionError
from skillmotion_io.embodiment_profiles import CANONICAL_PROFILE
from skillmotion_io.executor import batch_size_for, make_executor, map_batched
from skillmotion_io.ingest.admission import load_trackability_checks
from skillmotion_io.ingest.aliases import load_alias_file
from skillmotion_io.ingest.convert_job import (
    FileResult,
    SourceFile,
    already_converted,
    convert_files,
    converted_sources,
)
from skillmotion_io.ingest.fingerprint import Deduplicator
from skillmotion_io.library.compact import compact_library
from skillmotion_io.library.store import Library

COMMIT_EVERY = 64  # assets per library commit: what an interrupted job keeps
FILES_PER_TASK = 8  # files per executor task (results reach the library task by task)


def convert_sources(files: Sequence[SourceFile], library: Path, *, missing: Sequence[str] = (),
                    format_id: str | None = None, fps: float | None = None,
                    segment_range: tuple[float, float] | None = None, levelling: bool = True,
                    trackability: str | None = None, alias_file: str | None = None,
                    keep_duplicates: bool = False, workers: int | None = None, scheduler: str | None = None,
                    report_path: Path | None = None, on_start: Callable[[int], None] | None = None,
                    on_done: Callable[[FileResult], None] | None = None) -> dict[str, Any]:
    """Convert ``files`` (from :func:`skillmotion_io.ingest.convert_job.expand_sources`) into ``library``.

    ``missing`` are names that did not exist (reported as failed). A bad alias file or an
    unknown ``trackability`` check raises before any work. ``on_start`` gets the number of
    files to convert, ``on_done`` each file's result. Returns the report, also written to
    ``report_path`` (default ``LIBRARY/convert_report.json``).
    """
    started = time.perf_counter()
    if alias_file:
        load_alias_file(alias_file)  # a bad alias file is a usage error before any work
    if trackability:
        load_trackability_checks(trackability)  # an unknown name is a usage error before any work
    fresh = not library.exists()
    lib = Library(library, mode="a")
    dedup = Deduplicator(lib)
    add = (lambda batch: lib.add_many(batch, replace=True)) if keep_duplicates else dedup.add
    done_sources = converted_sources(lib.entries)
    todo = [s for s in files if not already_converted(done_sources, s.path)]
    unchanged = len(files) - len(todo)
    results: list[FileResult] = []
    pending: list = []
    if on_start:
        on_start(len(todo))

    def done(result: FileResult) -> None:
        results.append(result)
        pending.extend(result.assets)
        if len(pending) >= COMMIT_EVERY:
            add(pending)
            pending.clear()
        if on_done:
            on_done(result)

    try:
        if levelling and todo:
            robot_model_path(CANONICAL_PROFILE)  # fetch the model once here, not in every worker
        n = workers if len(todo) > 4 or scheduler else 1
        with make_executor(n, scheduler) as executor:
            # a task is a few files, their pieces gated together (a lockstep batch of physical checks)
            map_batched(partial(convert_files, format_id=format_id, fps=fps, segment_range=segment_range,
                                levelling=levelling, trackability=trackability, alias_file=alias_file),
                        todo, executor, min(FILES_PER_TASK, batch_size_for(len(todo), executor, n)), on_done=done)
        if pending:
            add(pending)
        held = set(lib.ids())
    finally:
        lib.close()
    if fresh and dedup.merges:  # duplicates that gave way left rows no asset uses: a fresh library has none
        compact_library(library)
    report = conversion_report(results, unchanged, list(missing), time.perf_counter() - started, library,
                               held=held)
    report["duplicates_merged"] = dedup.merges
    write_bytes_atomic(report_path or library / "convert_report.json", json.dumps(report, indent=2).encode())
    return report


def conversion_report(results: list[FileResult], unchanged: int, missing: list[str], seconds: float,
                      library: Path, held: set[str] | None = None) -> dict[str, Any]:
    """The report of a conversion: counts, formats, each asset's status and each failed or skipped file.

    Statuses and frames count the assets the library holds (``held``: duplicates merged away are not)."""
    assets = [a for r in results for a in r.assets]
    kept = list({a.id: a for a in assets if held is None or a.id in held}.values())
    status = Counter(a.status for a in kept)
    return {
        "library": str(library), "seconds": round(seconds, 3), "files": len(results) + unchanged,
        "files_unchanged": unchanged, "assets": len(assets), "admitted": status.get("admitted", 0),
        "repaired": status.get("repaired", 0), "quarantined": status.get("quarantined", 0),
        "frames": sum(a.trajectory.num_frames for a in kept),
        "formats": dict(Counter(r.format_id for r in results if r.format_id)),
        "assets_detail": [{"id": a.id, "status": a.status, "source": a.semantic.provenance.original_file,
                           "reasons": list(a.execution.admission.reasons)} for a in assets],
        "failed": [{"path": r.path, "code": r.code, "error": r.error, "named": r.named} for r in results
                   if r.error] + [{"path": m, "code": ConversionError.code,
                                   "error": f"{ConversionError.code} no such file or directory", "named": True}
                                  for m in missing],
        "skipped": [{"path": r.path, "reason": r.reason} for r in results if r.skipped],
    }
