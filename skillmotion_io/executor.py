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

from skillmotion_io.core.errors import UsageError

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
        client = _connect(Client, scheduler)
        try:
            yield client.get_executor()
        finally:
            client.close()
        return
    n = workers if workers is not None else default_workers()
    if n <= 1:
        yield None
        return
    pool = ProcessPoolExecutor(max_workers=n)
    try:
        yield pool
    except BaseException:
        stop_now(pool)
        raise
    pool.shutdown(wait=True)


SCHEDULER_TIMEOUT_S = 10


def _connect(client_type: Any, scheduler: str) -> Any:
    """A client of the scheduler at ``scheduler``; an unreachable or malformed address is a usage error naming it.
    Dask's scratch space goes to the temporary folder, not ``dask-scratch-space`` in the working directory."""
    import tempfile

    import dask

    if "://" not in scheduler and ":" not in scheduler:
        raise UsageError(f"--scheduler {scheduler!r}: expected an address such as tcp://host:8786",
                         field="--scheduler")
    dask.config.set({"temporary-directory": tempfile.gettempdir()})
    try:
        return client_type(scheduler, timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UsageError(f"cannot reach the Dask scheduler at {scheduler} within {SCHEDULER_TIMEOUT_S} s: "
                         f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}",
                         field="--scheduler") from None


def stop_now(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued jobs and end the running ones: an interrupted or failed run stops now, where leaving
    the pool's context normally would first run every job still queued (``shutdown(wait=True)``)."""
    workers = list((getattr(pool, "_processes", None) or {}).values())  # CPython's; shutdown drops them
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in workers:
        proc.terminate()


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
    try:
        for fut in as_completed(futures):
            results[futures[fut]] = fut.result()
            if on_done:
                on_done(results[futures[fut]])
    except BaseException:
        for fut in futures:  # an interruption or a failed job: nothing queued runs on (Dask included)
            fut.cancel()
        raise
    return results


LOCAL_BATCH_MOST = 64  # items per batch in this process: a few lockstep batches' worth, not a whole library in memory


def batch_size_for(n_items: int, executor: Executor | None, workers: int | None = None, most: int = 16) -> int:
    """Items per batch: in this process up to ``LOCAL_BATCH_MOST``, else spread over the workers, at most
    ``most`` each (small enough that a Dask cluster still balances batches, large enough to fill a
    lockstep batch)."""
    if executor is None:
        return max(1, min(n_items, LOCAL_BATCH_MOST))
    n = workers if workers is not None else default_workers()
    return max(1, min(most, -(-n_items // max(n, 1))))


def map_batched(fn: Callable[[list[Any]], list[T]], items: Iterable[Any], executor: Executor | None,
                batch_size: int, on_done: Callable[[T], None] | None = None) -> list[T]:
    """Apply ``fn`` to consecutive batches of ``items`` (in the executor, or here): each call gets a list
    and returns one result per item; results flattened in item order, ``on_done`` called per item."""
    items = list(items)
    size = max(1, batch_size)
    batches = [items[i:i + size] for i in range(0, len(items), size)]

    def each(results: list[T]) -> None:
        if on_done:
            for r in results:
                on_done(r)

    return [r for batch in map_unordered(fn, batches, executor, on_done=each) for r in batch]
