"""Batched lockstep execution (skillmotion_runner.batch) against single episodes: same seed, same record.

The comparison is bit-identical (``EpisodeRecord.to_dict()`` equal apart from ``wall_s``):
ONNX Runtime's CPU kernels give each row of a batch the float32 result that row gets alone,
and every episode keeps its own MjData, tracker state and random generator.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from skillmotion_io.ingest.convert_job import SourceFile, convert_file
from skillmotion_io.model import Trajectory
from skillmotion_runner.batch import PER_EPISODE_NOTE, BatchStats, EpisodeJob, policy_batch, run_episodes
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.execute import run_episode
from skillmotion_runner.reference import Reference
from skillmotion_runner.trackers import make_tracker

CLIPS = ("twist2/example_motions/0807_yanjie_walk_002.pkl", "gmt/motions/airkick_stand.pkl",
         "gmt/motions/dance.pkl")


def _head(traj: Trajectory, seconds: float) -> Trajectory:
    n = int(round(seconds * traj.fps)) + 1
    return traj.with_arrays(**{k: v[:n] for k, v in traj.arrays().items()})


@pytest.fixture(scope="module")
def references(shared_motions: Path) -> list[Reference]:
    """Three real clips cut to different lengths, so the batch's episodes end at different steps."""
    out = []
    for rel, seconds in zip(CLIPS, (1.5, 2.5, 2.0)):
        res = convert_file(SourceFile(path=shared_motions / rel, dataset=rel.split("/")[0], licence=None,
                                      explicit=True))
        assert res.error is None, res.error
        out.append(Reference(_head(res.assets[0].trajectory, seconds), res.assets[0].id))
    return out


def _jobs(references: list[Reference]) -> list[EpisodeJob]:
    return [EpisodeJob(ref, EpisodeConfig(seed=seed, joint_noise_rad=0.03 * seed))
            for ref in references for seed in (0, 2)]


def _record(rec) -> dict:
    d = rec.to_dict()
    d.pop("wall_s")
    return d


@pytest.mark.slow
@pytest.mark.parametrize("tracker_name", ["twist2", "pd"])
def test_batch_gives_the_single_episode_records(references, twist2_policy, tracker_name):
    tracker = make_tracker(tracker_name)
    jobs = _jobs(references)
    single = [run_episode(j.reference, tracker, j.config) for j in jobs]
    stats = BatchStats()
    done: list[int] = []
    batch = run_episodes(jobs, tracker, slots=4, threads=2, stats=stats, on_done=lambda i, r: done.append(i))
    assert [_record(r) for r in batch] == [_record(r) for r in single]
    assert sorted(done) == list(range(len(jobs)))
    lengths = {r.duration_s for r in single}
    assert len(lengths) > 1  # ragged: slots were refilled while others ran
    assert stats.episode_steps == sum(round(r.duration_s / tracker.spec.control_dt) for r in single)
    assert stats.control_steps < stats.episode_steps
    if tracker_name == "twist2":
        assert stats.policy_calls == stats.control_steps  # one ONNX call per control step for the whole batch
        assert stats.notes == []
    else:
        assert not any(r.success for r in single)  # pd falls: episodes that end early free their slot


def test_batch_one_policy_call_for_many_rows_equals_the_rows_alone(twist2_policy):
    policy = make_tracker("twist2").policy
    assert policy.batched
    rng = np.random.default_rng(5)
    for n in (2, 3, 7, 16):
        obs = [(rng.normal(size=1432), {}) for _ in range(n)]
        together = policy_batch(policy, obs)
        assert all(np.array_equal(a, policy(o)) for a, (o, _) in zip(together, obs))


def test_a_batch_one_policy_runs_per_episode_and_says_so(references):
    from skillmotion_io.core.errors import AssetError

    try:
        tracker = make_tracker("holosoma-wbt-ppo")
    except AssetError as exc:
        pytest.skip(f"holosoma policy not available: {exc}")
    assert not tracker.policy.batched
    jobs = _jobs(references)[:3]
    stats = BatchStats()
    batch = run_episodes(jobs, tracker, slots=3, threads=1, stats=stats)
    assert [_record(r) for r in batch] == [_record(run_episode(j.reference, tracker, j.config)) for j in jobs]
    assert stats.notes == [PER_EPISODE_NOTE]
    assert stats.policy_calls == stats.episode_steps


@pytest.mark.slow
def test_the_gate_checks_many_assets_as_it_checks_each():
    from skillmotion_io.motion.synthetic import generated_clip
    from skillmotion_runner.trackability import ExitCheckConfig, ExitTrackabilityCheck

    # pd stands about a second: the 0.6 s wave passes alone and tries earlier exits, the 3 s walk fails
    assets = [generated_clip("wave", seconds=0.6, seed=3), generated_clip("walk_forward", seconds=3.0, seed=2),
              generated_clip("wave", seconds=0.4, seed=4)]
    check = ExitTrackabilityCheck(ExitCheckConfig(tracker="pd", earlier_exits=2))
    together = check.check_many(assets)
    alone = [check(a) for a in assets]

    def facts(r):
        return r.evidence.result, r.evidence.measured, r.exit_feasibility

    assert [facts(r) for r in together] == [facts(r) for r in alone]
    assert {r.evidence.result for r in together} >= {"warn", "fail"}
    assert len(together[0].exit_feasibility.checked_frames) == 2


def test_rollouts_in_a_batch_are_the_rollouts_alone():
    from skillmotion_io.core.errors import AssetError
    from skillmotion_sources.rl_policy import Command, CommandSchedule, cached_source
    from skillmotion_sources.rl_policy.simulate import RolloutRun, simulate, simulate_many

    try:
        source = cached_source("holosoma-loco")
    except AssetError as exc:
        pytest.skip(f"holosoma LOCO policy not available: {exc}")
    runs = [RolloutRun(CommandSchedule.of(Command(1.0)), seed=1),
            RolloutRun(CommandSchedule.of(Command(1.6, vx=0.5)), seed=2),
            RolloutRun(CommandSchedule.of(Command(0.6), Command(0.8, yaw_rate=0.5)), seed=3)]
    together = simulate_many(source, runs, slots=2, threads=2)
    for run, rec in zip(runs, together):
        alone = simulate(source, run.schedule, run.seed, joint_noise_rad=run.joint_noise_rad)
        assert rec.num_frames == alone.num_frames and rec.ok == alone.ok
        for field in ("root_pos", "root_quat", "joint_pos", "contacts"):
            assert np.array_equal(getattr(rec, field), getattr(alone, field)), field
    assert len({r.num_frames for r in together}) == 3


@pytest.mark.slow
def test_perturbed_episodes_in_a_batch_are_the_episodes_alone(references, twist2_policy):
    from dataclasses import replace

    tracker = make_tracker("twist2")
    jobs = [replace(j, config=replace(j.config, perturb="sim2real")) for j in _jobs(references)]
    single = [run_episode(j.reference, tracker, j.config) for j in jobs]
    batch = run_episodes(jobs, tracker, slots=3, threads=2)
    assert [_record(r) for r in batch] == [_record(r) for r in single]
    assert all(any(e.kind == "perturbation" for e in r.events) for r in single)
