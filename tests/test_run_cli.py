"""``skillmotion run`` end to end on converted real clips: summaries, logs read back, batches, kills."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from skillmotion_runner.logs.mcap_log import read_episode_mcap
from skillmotion_runner.logs.testing import rrd_entity_paths, rrd_row_counts

CLIPS = ("twist2/example_motions/0807_yanjie_walk_008.pkl", "gmt/motions/squat.pkl")


def skillmotion(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", *args], capture_output=True, text=True,
                          cwd=cwd)


@pytest.fixture(scope="module")
def library(shared_motions, twist2_policy, tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("runlib")
    lib = root / "lib.skm-lib"
    res = skillmotion("convert", *(str(shared_motions / c) for c in CLIPS), "-o", str(lib), "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["admitted"] == 2
    return lib


@pytest.mark.slow
def test_single_run_prints_a_summary_and_writes_readable_logs(library, tmp_path):
    rrd, mcap = tmp_path / "walk.rrd", tmp_path / "walk.mcap"
    res = skillmotion("run", "twist2/0807_yanjie_walk_008.pkl", "--library", str(library), "--rrd", str(rrd),
                      "--mcap", str(mcap))
    assert res.returncode == 0, res.stderr
    assert "completed" in res.stdout and "joint error mean" in res.stdout
    episode = read_episode_mcap(mcap)
    assert not episode.truncated and episode.summary["success"] is True
    steps = int(episode.summary["duration_s"] / 0.02 + 0.5)
    assert len(episode.steps) == steps
    assert episode.tf_messages == episode.joint_state_messages == (steps + 1) // 2  # Foxglove channels at 25 Hz
    assert episode.header["tracker"] == "twist2"
    paths = rrd_entity_paths(rrd)
    assert "/robot/pelvis" in paths and "/joints/q/left_knee_joint" in paths and "/reference/pelvis" in paths
    assert rrd_row_counts(rrd)["/joints/q/left_knee_joint"] == steps


@pytest.mark.slow
def test_json_batch_with_two_trackers_and_failure_logs(library, tmp_path):
    logs = tmp_path / "logs"
    res = skillmotion("run", str(library), "--tracker", "twist2,pd", "--log", "failures", "--log-dir", str(logs),
                      "--workers", "2", "--json")
    assert res.returncode == 0, res.stderr
    records = json.loads(res.stdout)
    assert len(records) == 4
    for r in records:
        assert {"asset", "tracker", "success", "fall_time", "mean_joint_error"} <= set(r)
    by = {(r["tracker"], r["asset"]): r for r in records}
    assert by[("twist2", "twist2/0807_yanjie_walk_008.pkl")]["success"]
    # input order, once per tracker in --tracker order; each record names its source and the versions
    assert [r["tracker"] for r in records] == ["twist2", "twist2", "pd", "pd"]
    assert [r["asset"] for r in records[:2]] == [r["asset"] for r in records[2:]]
    for r in records:
        assert r["source"]["library"] == str(library) and r["source"]["id"] == r["asset"]
        assert len(r["source"]["content_sha256"]) == 64
        assert r["environment"]["packages"]["mujoco"] and r["environment"]["lock_sha256"]
    failures = [r for r in records if not r["success"]]
    assert failures and all(r["tracker"] == "pd" for r in failures)
    kept = sorted(p.name for p in logs.iterdir())
    assert len(kept) == 2 * len(failures)  # an .rrd and an .mcap per failed run, nothing for the successes
    assert all(".pd." in name for name in kept)


@pytest.mark.slow
def test_table_output_summarises_per_tracker(library, tmp_path):
    res = skillmotion("run", str(library), "--tracker", "twist2,pd", "--log", "none", "--workers", "1")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    table = lines[lines.index(next(line for line in lines if line.startswith("tracker "))) + 1:]
    rows = {line.split()[0]: line.split() for line in table if line.strip()}
    assert rows["twist2"][1:3] == ["2", "2"]  # 2 episodes, 2 successes
    assert rows["pd"][1] == "2"


@pytest.mark.slow
def test_unknown_tracker_and_missing_asset_are_usage_errors(library):
    res = skillmotion("run", "x", "--library", str(library), "--tracker", "nope")
    assert res.returncode == 2 and "unknown tracker" in res.stderr
    res = skillmotion("run", "no/such.pkl", "--library", str(library), "--log", "none", "--json")
    assert res.returncode == 1
    assert json.loads(res.stdout)[0]["error"].startswith("SKM602")


@pytest.mark.slow
def test_a_killed_run_leaves_a_recoverable_mcap(shared_motions, twist2_policy, tmp_path):
    long_clip = shared_motions / "g1_moves" / "dance" / "J_Dance2_Salsa" / "retarget" / "J_Dance2_Salsa.csv"
    lib = tmp_path / "lib.skm-lib"
    assert skillmotion("convert", str(long_clip), "-o", str(lib)).returncode == 0
    mcap = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "skillmotion_io.cli.main", "run", "g1_moves/J_Dance2_Salsa.csv",
                             "--library", str(lib), "--mcap", str(mcap)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not mcap.exists() or mcap.stat().st_size < 3_000_000):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    episode = read_episode_mcap(mcap)
    assert episode.truncated and episode.summary is None and episode.header is not None
    assert len(episode.steps) >= 150
    assert [s["step"] for s in episode.steps] == list(range(len(episode.steps)))


def test_dask_scheduler_returns_the_local_executors_records(library, capsys):
    """The Dask path against an in-process cluster: no worker processes to start, nothing timed.

    The scheduler and one single-threaded worker run in this process (``processes=False``, in-process
    transport), with connect timeouts far beyond any load and no memory limit to pause the worker;
    records of a noisy start with a fixed seed match the local executor's field for field except
    ``wall_s``.
    """
    import logging

    dask = pytest.importorskip("dask")
    distributed = pytest.importorskip("distributed")
    from skillmotion_io.cli.main import main

    argv = ["run", str(library), "--tracker", "kinematic,pd", "--seed", "3", "--noise", "0.02", "--log", "none",
            "--json"]

    def records(*extra: str) -> list[dict]:
        capsys.readouterr()
        assert main([*argv, *extra]) == 0
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in json.loads(capsys.readouterr().out)]

    local = records("--workers", "1")
    with dask.config.set({"distributed.comm.timeouts.connect": "600s", "distributed.comm.timeouts.tcp": "600s"}), \
            distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, memory_limit=0,
                                     dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        on_dask = records("--scheduler", cluster.scheduler_address)
    assert len(local) == 4 and all(r["seed"] == 3 for r in local)
    assert on_dask == local
    assert all(r["mean_joint_error"] > 1e-3 for r in local if r["tracker"] == "pd")  # physics, from a noisy start
