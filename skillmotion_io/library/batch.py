"""Run many jobs through the shared executor and commit their assets to a library as they finish.

Commits are batched (one index write per ``commit_every`` assets), so a killed batch
leaves a consistent library holding everything committed so far, and a rerun that
skips what is there finishes the rest.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

from skillmotion_io.executor import batch_size_for, make_executor, map_batched, map_unordered
from skillmotion_io.library.store import Library
from skillmotion_io.model import SkillAsset

R = TypeVar("R")
COMMIT_EVERY = 32
BATCH_MOST = 16  # jobs per batched task: a full lockstep batch, and still several tasks per worker


def run_into_library(library: str | Path, fn: Callable[[Any], Any], jobs: Iterable[Any], *,
                     assets_of: Callable[[R], Iterable[SkillAsset]], workers: int | None = 1,
                     scheduler: str | None = None, on_done: Callable[[R], None] | None = None,
                     commit_every: int = COMMIT_EVERY, batched: bool = False) -> list[R]:
    """Results of ``fn`` over ``jobs`` (in job order); each result's assets are added to ``library``.

    With ``batched``, ``fn`` takes a list of jobs and returns one result per job: each executor task
    is a batch (at most ``BATCH_MOST`` jobs, spread over the workers)."""
    jobs = list(jobs)
    pending: list[SkillAsset] = []
    with Library(library, mode="a") as lib:
        def done(result: R) -> None:
            pending.extend(assets_of(result))
            if len(pending) >= commit_every:
                lib.add_many(pending, replace=True)
                pending.clear()
            if on_done:
                on_done(result)

        with make_executor(workers if len(jobs) > 1 or scheduler else 1, scheduler) as executor:
            if batched:
                size = min(BATCH_MOST, batch_size_for(len(jobs), executor, workers, most=BATCH_MOST))
                results = map_batched(fn, jobs, executor, size, on_done=done)
            else:
                results = map_unordered(fn, jobs, executor, on_done=done)
        if pending:
            lib.add_many(pending, replace=True)
    return results
