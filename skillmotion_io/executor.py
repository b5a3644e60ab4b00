"""One way to run many independent jobs: a ``concurrent.futures`` executor.

Local processes by default; ``scheduler`` names a Dask distributed scheduler
(``tcp://host:8786``) for clusters, through the same Executor interface.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from typing import Any, TypeVar

from skillmotion_io.errors import UsageError

T = TypeVar("T")


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 8))


@contextlib.contextmanager
def make_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[Executor | None]:
    """Yield an executor, or None when one worker in this process is the better choice."""
    if scheduler:
        try:
            from distributed import Client
        except ImportError as exc:
            raise UsageError("--scheduler needs Dask: pip install 'skillmotion[dask]'") from exc
        client = Client(scheduler)
        try:
            yield client.get_executor()
        finally:
            client.close()
        return
    n = workers if workers is not None else default_workers()
    if n <= 1:
        yield None
        return
    with ProcessPoolExecutor(max_workers=n) as pool:
        yield pool


def map_unordered(fn: Callable[..., T], items: Iterable[Any], executor: Executor | None,
                  on_done: Callable[[T], None] | None = None) -> list[T]:
    """Apply ``fn`` to each item (in the executor, or here); results in item order."""
    items = list(items)
    results: list[Any] = [None] * len(items)
    if executor is None:
        for i, item in enumerate(items):
            results[i] = fn(item)
            if on_done:
                on_done(results[i])
        return results
    futures: dict[Future, int] = {executor.submit(fn, item): i for i, item in enumerate(items)}
    for fut in as_completed(futures):
        results[futures[fut]] = fut.result()
        if on_done:
            on_done(results[futures[fut]])
    return results
