"""Ctrl-C at any moment: exit 130 within 2 s, one line, no traceback, no worker left behind, the library
valid, and a rerun completes it. SIGINT goes to the whole process group, as a terminal sends it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from skillmotion_io.library.store import Library
from skillmotion_io.validation.validator import validate_path

pytestmark = [pytest.mark.slow, pytest.mark.shared]

EXE = Path(sys.executable).with_name("skillmotion")
LINE = "skillmotion: SKM004 interrupted\n"
PYTHON_STARTING = "Fatal Python error: init_import_site"  # CPython's own report of a SIGINT during its start-up
BOUND_S = 2.0
# start-up (imports), the first files, workers busy, commits under way; the early ones repeated, where a
# hang was rare (once in 9 tries before)
DELAYS_S = (0.15, 0.4, 0.8, 1.5, 2.5, 3.5, 0.8, 1.5, 2.5)


def _interrupt(argv: list[str], delay: float, cwd: Path) -> tuple[int, float, str]:
    proc = subprocess.Popen([str(EXE), *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd,
                            start_new_session=True)
    time.sleep(delay)
    sent = time.monotonic()
    try:
        os.killpg(proc.pid, signal.SIGINT)
    except ProcessLookupError:  # it finished first: nothing was interrupted
        proc.communicate()
        return proc.returncode, 0.0, ""
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"{argv[0]} hung after SIGINT at {delay} s")
    elapsed = time.monotonic() - sent
    # the workers get the same SIGINT; on a loaded machine one may take a moment longer than the main process
    # to be reaped: each must be gone within the same bound, none may be left running
    deadline = time.monotonic() + BOUND_S
    while True:
        left = subprocess.run(["ps", "-o", "pid=", "-s", str(proc.pid)], capture_output=True, text=True).stdout.split()
        if not left or time.monotonic() > deadline:
            break
        time.sleep(0.1)
    assert not left, f"processes left behind {BOUND_S:g} s after SIGINT at {delay} s: {left}"
    return proc.returncode, elapsed, err


@pytest.mark.slow
def test_convert_interrupted_at_several_points(shared_motions, tmp_path):
    lib = tmp_path / "lib.skm-lib"
    argv = ["convert", str(shared_motions / "gmt"), str(shared_motions / "twist2"), "-o", str(lib),
            "--workers", "2"]
    interrupted = 0
    for delay in DELAYS_S:
        code, elapsed, err = _interrupt(argv, delay, tmp_path)
        if code == 0:
            continue  # the rerun finished before the signal
        if err.startswith(PYTHON_STARTING):
            continue  # the interpreter itself was still starting: none of the command's code had run yet
        interrupted += 1
        assert code == 130 and err == LINE and elapsed < BOUND_S, (delay, code, elapsed, err)
        if lib.exists():
            assert all(r.is_valid() for r in validate_path(lib)), f"library invalid after SIGINT at {delay} s"
    assert interrupted >= len(DELAYS_S) // 2
    done = subprocess.run([str(EXE), *argv], capture_output=True, text=True, cwd=tmp_path)  # a rerun resumes
    assert done.returncode == 0, done.stderr
    with Library(lib) as store:
        assert len(store) >= 10
    assert not [p for p in tmp_path.iterdir() if p.name != "lib.skm-lib"]


@pytest.mark.slow
def test_run_interrupted_during_episodes(shared_motions, tmp_path):
    lib = tmp_path / "lib.skm-lib"
    assert subprocess.run([str(EXE), "convert", str(shared_motions / "gmt"), "-o", str(lib)],
                          capture_output=True).returncode == 0
    for delay in (0.5, 2.0, 4.0):
        code, elapsed, err = _interrupt(["run", str(lib), "--tracker", "pd", "--workers", "2", "--json"], delay,
                                        tmp_path)
        assert code in (0, 1) or (code == 130 and err == LINE and elapsed < BOUND_S), (delay, code, elapsed, err)
    assert sorted(p.name for p in tmp_path.iterdir()) in (["lib.skm-lib"], ["lib.skm-lib", "runs"])
