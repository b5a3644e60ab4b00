"""The shared executor (skillmotion_io.executor): results in item order, and an interrupted run stops at
once, its queued jobs never started and its running ones ended, instead of finishing the queue first."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from skillmotion_io.executor import batch_size_for, make_executor, map_batched, map_unordered


def _square(x: int) -> int:
    return x * x


def _mark_after(args: tuple[Path, int, float]) -> int:
    """Sleep, then leave a file: a job that ran to its end leaves its mark."""
    folder, i, sleep_s = args
    time.sleep(sleep_s)
    (folder / f"{i}.done").write_text("")
    return i


def test_results_come_back_in_item_order_in_processes_and_here():
    with make_executor(2) as pool:
        assert pool is not None
        assert map_unordered(_square, range(12), pool) == [i * i for i in range(12)]
    with make_executor(1) as here:
        assert here is None
        assert map_batched(lambda xs: [x + 1 for x in xs], range(7), here, 3) == list(range(1, 8))
    assert batch_size_for(100, None) == 64 and batch_size_for(10, object(), workers=2) == 5  # type: ignore[arg-type]


@pytest.mark.slow
def test_an_interrupted_run_neither_starts_its_queue_nor_lets_running_jobs_finish(tmp_path):
    """Ten 0.5 s jobs on two workers; the caller is interrupted when the first result arrives. Two more were
    running then and none was queued to start: at most three marks, even after the others' time has passed."""
    seen: list[int] = []

    def interrupt(result: int) -> None:
        seen.append(result)
        raise KeyboardInterrupt

    jobs = [(tmp_path, i, 0.5) for i in range(10)]
    with pytest.raises(KeyboardInterrupt):
        with make_executor(2) as pool:
            map_unordered(_mark_after, jobs, pool, on_done=interrupt)
    time.sleep(1.5)  # long enough for a job left running, or started from the queue, to leave its mark
    marks = sorted(int(p.stem) for p in tmp_path.glob("*.done"))
    assert len(seen) == 1 and seen[0] in marks
    assert len(marks) <= 3, marks


def test_a_failing_job_stops_the_run_with_its_own_error(tmp_path):
    def fail_on_first(result: int) -> None:
        raise ValueError(f"job {result} was bad")

    with pytest.raises(ValueError, match="was bad"):
        with make_executor(2) as pool:
            map_unordered(_mark_after, [(tmp_path, i, 0.3) for i in range(8)], pool, on_done=fail_on_first)
    time.sleep(1.0)
    assert len(list(tmp_path.glob("*.done"))) <= 3
