"""Runner speed on a real TWIST2 walk: measurements only, each returning a frozen dataclass.

The walk is ../shared/motions/twist2/example_motions/0807_yanjie_walk_003.pkl converted by the
project's pipeline (``convert_file``, 492 frames, 16.4 s), tracked by ``twist2`` (50 Hz control,
20 physics steps per control step). What is measured:

* **core loop** (``bare_loop``): the stepping core (``skillmotion_runner.stepping.Episode``) with no observer,
  so physics, policy, divergence, contact and fall checks but no metrics, records or logging.
  Real-time factor (RTF) = simulated s / wall s.
* **runner** (``runner_once``): ``run_episode`` with no loggers, MCAP only, Rerun only, or both
  (files in a temporary directory); wall time is the whole call, loggers' open and close included.
* **batch** (``batch_loop``): 16 episodes of the walk in lockstep (``skillmotion_runner.batch``) on one or two
  cores: simulated s per CPU s (one core) or per wall s (two threads).
* **memory** (``memory_child``, in a fresh process) and a **profile** (``profile_runner``).

Reports (text and JSON) are ``bench/bench_runner_report.py`` and ``skillmotion bench speed``;
``python bench/bench_runner.py`` runs the former.
"""

from __future__ import annotations

import cProfile
import gc
import os
import pstats
import resource
import shutil
import tempfile
import time
import tracemalloc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_io.model import Trajectory
from skillmotion_io.motion.build import make_trajectory
from skillmotion_runner.batch import BatchStats, EpisodeJob, run_episodes
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.execute import run_episode
from skillmotion_runner.logs.mcap_log import McapEpisodeLogger
from skillmotion_runner.logs.rerun_log import RerunEpisodeLogger
from skillmotion_runner.reference import Reference
from skillmotion_runner.stepping import Episode
from skillmotion_runner.trackers import make_tracker
from skillmotion_runner.trackers.base import PolicyTracker, Tracker

REPO = Path(__file__).resolve().parents[1]
DEFAULT_MOTIONS = REPO.parent / "shared" / "motions"
DEFAULT_CLIP = "twist2/example_motions/0807_yanjie_walk_003.pkl"
LONG_REPEATS = 4
BATCH = 16
RATIO_TARGET = 0.8
OVERHEAD_TARGET = 0.15
MEMORY_RATIO_LIMIT = 1.5  # "bounded": well under the 4x that per-step retention would give
BATCH_1CORE_TARGET = 1.5
BATCH_2CORES_TARGET = 2.5


# -- reference ------------------------------------------------------------------------------------


def load_walk(motions: Path = DEFAULT_MOTIONS, clip: str = DEFAULT_CLIP) -> tuple[Trajectory, str]:
    from skillmotion_io.ingest.convert_job import SourceFile, convert_file, licence_for

    path = (motions / clip).resolve()
    if not path.is_file():
        raise SystemExit(f"no motion at {path}: nothing to measure (pass --motions)")
    result = convert_file(SourceFile(path=path, dataset=Path(clip).parts[0], explicit=True, licence=licence_for(path)))
    if result.error or not result.assets:
        raise SystemExit(f"{path}: conversion failed: {result.error}")
    asset = result.assets[0]
    return asset.trajectory, asset.id


def repeat_walk(traj: Trajectory, n: int) -> Trajectory:
    """The walk ``n`` times: each copy turned (yaw) and moved so its first frame is the previous copy's last."""
    q = np.asarray(traj.joint_pos, dtype=np.float64)
    pos = np.asarray(traj.root_pos, dtype=np.float64)
    quat = traj.root_quat_wxyz()
    qs, ps, rs = [q], [pos], [quat]
    for _ in range(n - 1):
        end_pos, end_quat = ps[-1][-1], rs[-1][-1]
        turn = rotations.yaw_quat(rotations.yaw(end_quat) - rotations.yaw(quat[0]))
        rel = pos - pos[0]
        rel[:, 2] = 0.0
        moved = rotations.quat_rotate(np.broadcast_to(turn, rel.shape[:-1] + (4,)), rel)
        moved[:, :2] += end_pos[:2]
        moved[:, 2] = pos[:, 2]
        turned = rotations.quat_mul(np.broadcast_to(turn, quat.shape), quat)
        qs.append(q[1:])
        ps.append(moved[1:])
        rs.append(turned[1:])
    return make_trajectory(fps=traj.fps, joint_names=traj.joint_names, joint_pos=np.concatenate(qs),
                           root_pos=np.concatenate(ps), root_quat_wxyz=np.concatenate(rs))


def head(traj: Trajectory, seconds: float) -> Trajectory:
    n = int(seconds * traj.fps) + 1
    return make_trajectory(fps=traj.fps, joint_names=traj.joint_names, joint_pos=np.asarray(traj.joint_pos)[:n],
                           root_pos=np.asarray(traj.root_pos)[:n], root_quat_wxyz=traj.root_quat_wxyz()[:n])


@contextmanager
def one_core() -> Iterator[int | None]:
    """Pin this process to one CPU (the last allowed) while inside; threads started inside stay on it."""
    if not hasattr(os, "sched_getaffinity"):
        yield None
        return
    allowed = os.sched_getaffinity(0)
    core = max(allowed)
    os.sched_setaffinity(0, {core})
    try:
        yield core
    finally:
        os.sched_setaffinity(0, allowed)


# -- loops ----------------------------------------------------------------------------------------


_AS_DICT = codec(encode=dict, decode=lambda d: tuple(d.items()))  # (name, value) pairs, written as an object


@dataclass(frozen=True)
class LoopTiming(JsonRecord, order=(..., "rtf", "us_per_step"), coerce=False):
    """One timed run: wall and CPU time (all threads; ``other_threads_cpu_s`` those not the main one)."""

    wall_s: float
    cpu_s: float
    other_threads_cpu_s: float
    sim_s: float
    steps: int
    success: bool = True
    fall_cause: str | None = None
    root_drift_m: float | None = None
    loop_wall_s: float | None = None  # the in-loop time a record reports (runner only)
    file_bytes: tuple[tuple[str, int], ...] = field(default=(), metadata=_AS_DICT)
    phases: tuple[tuple[str, float], ...] = field(default=(), metadata=_AS_DICT)  # timed pieces of the core loop (s)

    @property
    def rtf(self) -> float:
        return self.sim_s / self.wall_s

    @property
    def us_per_step(self) -> float:
        return self.wall_s / max(self.steps, 1) * 1e6



class _Clock:
    def __init__(self) -> None:
        self.cpu, self.main, self.wall = time.process_time(), time.thread_time(), time.perf_counter()

    def stop(self) -> tuple[float, float, float]:
        """(wall, cpu, other threads' cpu) since the start."""
        cpu, main = time.process_time() - self.cpu, time.thread_time() - self.main
        return time.perf_counter() - self.wall, cpu, cpu - main


class _TimedPolicy:
    """Wraps a tracker's policy to add up the time spent in it (ONNX session + float32 casts)."""

    def __init__(self, policy: Callable[..., np.ndarray]) -> None:
        self.policy, self.seconds = policy, 0.0

    def __call__(self, *args: Any, **kwargs: Any) -> np.ndarray:
        t = time.perf_counter()
        out = self.policy(*args, **kwargs)
        self.seconds += time.perf_counter() - t
        return out


def bare_loop(reference: Reference, tracker: Tracker, phases: bool = False) -> LoopTiming:
    """The stepping core with no observer. With ``phases`` each piece is timed (adds perf_counter calls)."""
    ep = Episode(reference, tracker.spec, EpisodeConfig())
    tracker.reset(reference, ep.observation)
    timed = _TimedPolicy(tracker.policy) if phases and isinstance(tracker, PolicyTracker) else None
    if timed is not None:
        cast(PolicyTracker, tracker).policy = timed
    t_act = t_step = t_after = 0.0
    try:
        clock = _Clock()
        if not phases:
            while not ep.done:
                ep.apply(*tracker.act(ep.t, ep.observation))
                if ep.needs_physics:
                    ep.physics()
                ep.after_physics()
        else:
            now = time.perf_counter
            while not ep.done:
                t0 = now()
                out = tracker.act(ep.t, ep.observation)
                t1 = now()
                ep.apply(*out)
                if ep.needs_physics:
                    ep.physics()
                t2 = now()
                ep.after_physics()
                t3 = now()
                t_act, t_step, t_after = t_act + t1 - t0, t_step + t2 - t1, t_after + t3 - t2
        wall, cpu, other = clock.stop()
    finally:
        if timed is not None:
            cast(PolicyTracker, tracker).policy = timed.policy
    sim = ep.k * ep.dt
    drift = float(np.linalg.norm(ep.proprio.root_pos[:2] - reference.at(sim).root_pos[:2]))
    pieces: tuple[tuple[str, float], ...] = ()
    if timed is not None:
        pieces = (("physics_s", t_step), ("act_s", t_act), ("onnx_s", timed.seconds),
                  ("observation_s", t_act - timed.seconds), ("after_physics_s", t_after),
                  ("loop_other_s", wall - t_step - t_act - t_after))
    return LoopTiming(wall_s=wall, cpu_s=cpu, other_threads_cpu_s=other, sim_s=sim, steps=ep.k,
                      success=ep.fall is None and ep.failure is None, root_drift_m=drift, phases=pieces)


LOGGERS: dict[str, Callable[[Path], tuple[Any, ...]]] = {
    "off": lambda d: (),
    "mcap": lambda d: (McapEpisodeLogger(d / "episode.mcap"),),
    "rerun": lambda d: (RerunEpisodeLogger(d / "episode.rrd"),),
    "both": lambda d: (McapEpisodeLogger(d / "episode.mcap"), RerunEpisodeLogger(d / "episode.rrd")),
}


def runner_once(reference: Reference, tracker: Tracker, logging: str, work: Path) -> LoopTiming:
    """``run_episode`` with the ``logging`` configuration's loggers writing under ``work``."""
    out_dir = work / logging
    shutil.rmtree(out_dir, ignore_errors=True)
    out_dir.mkdir(parents=True)
    loggers = LOGGERS[logging](out_dir)
    clock = _Clock()
    rec = run_episode(reference, tracker, EpisodeConfig(), loggers)
    wall, cpu, other = clock.stop()
    sizes = tuple(sorted((p.suffix.lstrip("."), p.stat().st_size) for p in out_dir.iterdir()))
    return LoopTiming(wall_s=wall, cpu_s=cpu, other_threads_cpu_s=other, sim_s=rec.duration_s,
                      steps=round(rec.duration_s / tracker.spec.control_dt), success=rec.success,
                      fall_cause=rec.fall_cause, root_drift_m=rec.root_drift_m, loop_wall_s=rec.wall_s,
                      file_bytes=sizes)


@dataclass(frozen=True)
class BatchTiming:
    """``n`` episodes in lockstep: the time, and simulated seconds per CPU and per wall second."""

    n: int
    threads: int
    timing: LoopTiming
    policy_calls: int
    notes: tuple[str, ...]

    @property
    def sim_per_cpu_s(self) -> float:
        return self.timing.sim_s / self.timing.cpu_s

    @property
    def sim_per_wall_s(self) -> float:
        return self.timing.sim_s / self.timing.wall_s

    def to_dict(self) -> dict[str, Any]:
        return {"n": self.n, "threads": self.threads, "policy_calls": self.policy_calls, "notes": list(self.notes),
                "sim_per_cpu_s": self.sim_per_cpu_s, "sim_per_wall_s": self.sim_per_wall_s,
                **{f"batch_{k}": v for k, v in self.timing.to_dict().items()}}


def batch_loop(reference: Reference, tracker: Tracker, n: int = BATCH, threads: int = 1) -> BatchTiming:
    """``n`` episodes of ``reference`` (seeds 0..n-1, no noise: the core loop's work n times) in one batch."""
    jobs = [EpisodeJob(reference, EpisodeConfig(seed=i)) for i in range(n)]
    stats = BatchStats()
    clock = _Clock()
    records = run_episodes(jobs, tracker, slots=n, threads=threads, stats=stats)
    wall, cpu, other = clock.stop()
    sim = sum(r.duration_s for r in records)
    timing = LoopTiming(wall_s=wall, cpu_s=cpu, other_threads_cpu_s=other, sim_s=sim, steps=stats.episode_steps,
                        success=all(r.success for r in records))
    return BatchTiming(n=n, threads=threads, timing=timing, policy_calls=stats.policy_calls, notes=tuple(stats.notes))


def _process_batch(motions: Path, clip: str, seconds: float | None, n: int, barrier: Any) -> BatchTiming:
    from skillmotion_runner.reference import Reference

    walk, name = load_walk(motions, clip)
    reference = Reference(head(walk, seconds) if seconds else walk, name)
    tracker = make_tracker("twist2")
    batch_loop(Reference(head(walk, 0.5), "warm-up"), tracker, 1)
    barrier.wait()  # every process starts its timed batch together
    return batch_loop(reference, tracker, n, threads=1)


def batch_processes(motions: Path, clip: str, seconds: float | None, n: int = BATCH,
                    processes: int = 2) -> BatchTiming:
    """``n`` episodes split over ``processes`` processes (a batch each, one physics thread each), started
    together: wall time the slowest process's, CPU time the sum (what the shared executor's workers do)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(processes, mp_context=ctx) as pool:
        barrier = manager.Barrier(processes)
        sizes = [n // processes + (i < n % processes) for i in range(processes)]
        parts = list(pool.map(_process_batch, *zip(*[(motions, clip, seconds, k, barrier) for k in sizes])))
    t = [p.timing for p in parts]
    timing = LoopTiming(wall_s=max(x.wall_s for x in t), cpu_s=sum(x.cpu_s for x in t),
                        other_threads_cpu_s=sum(x.other_threads_cpu_s for x in t), sim_s=sum(x.sim_s for x in t),
                        steps=sum(x.steps for x in t), success=all(x.success for x in t))
    return BatchTiming(n=n, threads=processes, timing=timing, policy_calls=sum(p.policy_calls for p in parts),
                       notes=(f"{processes} processes",))


@dataclass(frozen=True)
class PhysicsRates(JsonRecord, coerce=False):
    """Microseconds per model and control step (``decimation`` mj_steps) for ``n`` G1 models, three ways."""

    n: int
    sequential_us: float  # mj_step on each model in turn, this thread
    threads_us: float  # skillmotion_runner.batch.PhysicsPool: two Python threads (mj_step releases the GIL)
    rollout_us: float  # mujoco.rollout with a persistent two-thread pool, the held control


def physics_rates(reference: Reference, tracker: Tracker, n: int = BATCH, steps: int = 25,
                  threads: int = 2) -> PhysicsRates:
    """The three ways of stepping ``n`` models from the reference's first frame, holding the default pose."""
    import mujoco
    from mujoco import rollout

    from skillmotion_runner.batch import PhysicsPool

    eps = [Episode(reference, tracker.spec, EpisodeConfig(seed=i, joint_noise_rad=0.01)) for i in range(n)]
    for ep in eps:
        ep.data.ctrl[:] = tracker.spec.default_pose
    nstep = tracker.spec.decimation

    def timed(fn: Callable[[], None]) -> float:
        t = time.perf_counter()
        for _ in range(steps):
            fn()
        return (time.perf_counter() - t) / steps / n * 1e6

    def in_turn() -> None:
        for ep in eps:
            ep.physics()

    seq = timed(in_turn)
    with PhysicsPool(threads) as pool:
        thr = timed(lambda: pool.step(eps))
    m = eps[0].model
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros((n, mujoco.mj_stateSize(m, spec)))
    for i, ep in enumerate(eps):
        mujoco.mj_getState(m, ep.data, state[i], spec)
    ctrl = np.tile(np.asarray(tracker.spec.default_pose), (n, 1, 1))
    datas = [mujoco.MjData(m) for _ in range(threads)]
    with rollout.Rollout(nthread=threads) as r:
        def roll() -> None:
            out, _ = r.rollout([m] * n, datas, state, ctrl, nstep=nstep)
            state[:] = out[:, -1, :]
        rol = timed(roll)
    return PhysicsRates(n=n, sequential_us=seq, threads_us=thr, rollout_us=rol)


# -- memory (child processes) ---------------------------------------------------------------------


@dataclass(frozen=True)
class MemoryUse(JsonRecord, order=(..., "rss_growth_bytes"), coerce=False):
    which: str
    sim_s: float
    success: bool
    tracemalloc_peak_bytes: int
    maxrss_before_bytes: int
    maxrss_after_bytes: int
    file_bytes: tuple[tuple[str, int], ...] = field(metadata=_AS_DICT)

    @property
    def rss_growth_bytes(self) -> int:
        return self.maxrss_after_bytes - self.maxrss_before_bytes


def memory_child(which: str, motions: Path, clip: str) -> MemoryUse:
    """One logged episode's memory (the walk, or ``LONG_REPEATS`` times it), after a 1 s warm-up episode."""
    walk, name = load_walk(motions, clip)
    traj = walk if which == "short" else repeat_walk(walk, LONG_REPEATS)
    reference = Reference(traj, f"{name} x{1 if which == 'short' else LONG_REPEATS}")
    tracker = make_tracker("twist2")
    work = Path(tempfile.mkdtemp(prefix="skm-bench-runner-mem-"))
    try:
        runner_once(Reference(head(walk, 1.0), "warm-up"), tracker, "both", work)  # caches, meshes, rerun start-up
        gc.collect()
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        tracemalloc.start()
        res = runner_once(reference, tracker, "both", work)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    finally:
        shutil.rmtree(work, ignore_errors=True)
    kb = 1024  # ru_maxrss is in KiB on Linux
    return MemoryUse(which=which, sim_s=res.sim_s, success=res.success, tracemalloc_peak_bytes=peak,
                     maxrss_before_bytes=rss0 * kb, maxrss_after_bytes=rss1 * kb, file_bytes=res.file_bytes)


# -- profile --------------------------------------------------------------------------------------

KEY_FUNCTIONS: tuple[tuple[str, str | None, tuple[str, ...]], ...] = (  # (label, file suffix, function names)
    ("mujoco.mj_step", None, ("mj_step",)),
    ("Twist2Tracker.act", "trackers/base.py", ("act",)),
    ("  Twist2Tracker.observation", "trackers/twist2.py", ("observation",)),
    ("  ONNX InferenceSession.run", None, ("run' of 'onnxruntime",)),
    ("Reference.at (runner + tracker)", "runner/reference.py", ("at",)),
    ("proprio_of", "runner/stepping.py", ("proprio_of",)),
    ("ContactClassifier.classify", "runner/stepping.py", ("classify",)),
    ("FallDetector.condition + update", "runner/falls.py", ("condition", "update")),
    ("EpisodeMetrics.step", "runner/episode_metrics.py", ("step",)),
    ("McapEpisodeLogger.step", "logs/mcap_log.py", ("step",)),
    ("RerunEpisodeLogger.step", "logs/rerun_log.py", ("step",)),
    ("  RerunEpisodeLogger._flush_chunk", "logs/rerun_log.py", ("_flush_chunk",)),
    ("logger open (MCAP + Rerun)", "runner/logs/", ("open",)),
    ("logger close (MCAP + Rerun)", "runner/logs/", ("close",)),
)


@dataclass(frozen=True)
class ProfileRow:
    function: str
    calls: int
    cumtime_s: float
    fraction: float


@dataclass(frozen=True)
class Profile(JsonRecord, coerce=False):
    logging: str
    total_s: float
    top: tuple[ProfileRow, ...]
    key: tuple[ProfileRow, ...]


def profile_runner(reference: Reference, tracker: Tracker, work: Path, logging: str) -> Profile:
    """``cProfile`` of ``run_episode`` (cProfile inflates Python-level calls): top 8 and key functions."""
    prof = cProfile.Profile()
    out_dir = work / f"profile-{logging}"
    shutil.rmtree(out_dir, ignore_errors=True)
    out_dir.mkdir(parents=True)
    loggers = LOGGERS[logging](out_dir)
    prof.enable()
    run_episode(reference, tracker, EpisodeConfig(), loggers)
    prof.disable()
    table: dict[Any, Any] = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    total = max(ct for (_, _, fn), (_, _, _, ct, _) in table.items() if fn == "run_episode")
    top = []
    for (file, line, fn), (_, nc, _, ct, _) in sorted(table.items(), key=lambda kv: kv[1][3], reverse=True):
        if fn in ("run_episode", "profile_runner") or (file == "~" and fn == "<built-in method builtins.exec>"):
            continue
        where = fn if file == "~" else f"{Path(file).parent.name}/{Path(file).name}:{line}({fn})"
        top.append(ProfileRow(where, nc, ct, ct / total))
        if len(top) == 8:
            break
    keys = []
    for label, suffix, wanted in KEY_FUNCTIONS:
        ct = calls = 0.0
        for (file, _, fn), (_, nc, _, c, _) in table.items():
            if suffix is None:
                hit = file == "~" and any(n in fn for n in wanted)
            else:
                hit = (file.replace("\\", "/").endswith(suffix) or (suffix.endswith("/") and suffix in file)) \
                    and fn in wanted
            if hit:
                ct, calls = ct + c, calls + nc
        keys.append(ProfileRow(label, int(calls), ct, ct / total))
    return Profile(logging=logging, total_s=total, top=tuple(top), key=tuple(keys))


if __name__ == "__main__":  # the report (run as a module, so this file does not import its reporter)
    import runpy

    runpy.run_module("skillmotion_bench.bench_runner_report", run_name="__main__")
