"""One run as a picklable job, so that batches go through the shared executor.

A job names its asset (a file, or an id in a library), the tracker and the logging
policy; the worker loads everything itself. A worker is handed a list of jobs
(``run_jobs``) and runs them as lockstep batches (``skillmotion_runner.batch``), so the shared
executor (local processes or Dask) distributes batches. Results are plain dicts (the
episode record), so they cross process and Dask boundaries unchanged.

Jobs that cannot join a batch run one at a time: a routed composition on ``skillmotion_runner.routed``, and a
job that recovers (``recover``) on the function ``run_jobs`` is given for it. The core does not import
recovery: ``skillmotion_runner.recovery.recover_jobs.run_jobs`` is ``run_jobs`` with its supervisor.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from skillmotion_io.model import SkillAsset
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.logs.base import EpisodeLogger
from skillmotion_runner.records import EpisodeRecord
from skillmotion_runner.reference import Reference
from skillmotion_runner.trackers import Tracker, make_tracker

if TYPE_CHECKING:
    from skillmotion_runner.routed import Supervised

LOG_POLICIES = ("all", "failures", "none")


@dataclass(frozen=True, kw_only=True)
class RunJob:
    asset: str  # a file path, or an asset id when ``library`` is set
    library: str | None = None
    tracker: str = "twist2"
    policy_path: str | None = None
    seed: int = 0
    joint_noise_rad: float = 0.0
    perturb: str = "nominal"  # a skillmotion_runner.perturb profile
    log_dir: str | None = None  # where logs go when no explicit file is given
    log: str = "all"  # all | failures | none
    rrd: str | None = None  # explicit output files (single runs)
    mcap: str | None = None
    meshes: str = "simplified"  # the .rrd's robot: full | simplified | none (skillmotion_runner.logs.rerun_meshes.MESH_DETAILS)
    recover: bool = False  # watch for falls, recover and replan (skillmotion_runner.recovery.recover_jobs)
    recover_with: str = "tracker"  # the recovery controller (RecoveryConfig.controller): tracker, loco or auto
    replan_library: str | None = None  # the library the replanner composes from (default: ``library``)


Recover = Callable[[SkillAsset, RunJob], dict[str, Any]]  # runs one recovering job: its record


def safe_name(text: str) -> str:
    """A file-name-safe version of an asset id (``asap/x.pkl`` -> ``asap__x.pkl``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text.replace("/", "__")).strip("_") or "asset"


@lru_cache(maxsize=4)
def tracker_for(name: str, policy_path: str | None = None) -> Tracker:
    """One tracker per process and configuration (an ONNX session is costly to open)."""
    return make_tracker(name, Path(policy_path) if policy_path else None)


def load_job_asset(job: RunJob) -> SkillAsset:
    from skillmotion_io.io import read_asset
    from skillmotion_io.library.store import Library

    if job.library:
        with Library(job.library) as lib:
            return lib.get(job.asset)
    return read_asset(Path(job.asset))


def log_paths(job: RunJob, asset_id: str) -> tuple[Path | None, Path | None]:
    if job.log == "none" and not (job.rrd or job.mcap):
        return None, None
    tracker = Path(job.tracker).stem if job.tracker.endswith(".json") else job.tracker
    base = f"{safe_name(asset_id)}.{safe_name(tracker)}.s{job.seed}" + ("" if job.perturb == "nominal" else f".{job.perturb}")
    folder = Path(job.log_dir or "runs")
    rrd = Path(job.rrd) if job.rrd else (None if job.mcap else folder / f"{base}.rrd")
    mcap = Path(job.mcap) if job.mcap else (None if job.rrd else folder / f"{base}.mcap")
    return rrd, mcap


def load_error(job: RunJob, exc: Any) -> dict[str, Any]:
    """The record of a job that could not start (its asset, or a tracker it names): the error's code and text."""
    return {"asset": job.asset, "tracker": job.tracker, "seed": job.seed, "success": False, "fall_time": None,
            "mean_joint_error": None, "error": f"{exc.code} {exc.message}"}


def run_job(job: RunJob) -> dict[str, Any]:
    """Run one episode; never raises for a bad asset (the record says what went wrong)."""
    return run_jobs([job])[0]


def run_jobs(jobs: list[RunJob], *, slots: int | None = None, threads: int = 1,
             recover: Recover | None = None) -> list[dict[str, Any]]:
    """Run many jobs in this process, in lockstep batches per tracker (``skillmotion_runner.batch``); results in job
    order; ``recover`` runs the jobs that recover. Never raises for a bad asset (its record says what went wrong)."""
    from skillmotion_io.core.errors import SkillMotionError

    out: list[dict[str, Any] | None] = [None] * len(jobs)
    assets: dict[int, SkillAsset] = {}
    for i, job in enumerate(jobs):
        try:
            assets[i] = load_job_asset(job)
        except SkillMotionError as exc:
            out[i] = load_error(job, exc)
    for i, record in zip(assets, run_assets([(assets[i], jobs[i]) for i in assets], slots=slots, threads=threads,
                                            recover=recover)):
        out[i] = record
    return [_with_source(r, job, assets.get(i)) for i, (r, job) in enumerate(zip(out, jobs)) if r is not None]


def _with_source(record: dict[str, Any], job: RunJob, asset: SkillAsset | None) -> dict[str, Any]:
    """The record with what it ran (the file, or the library and id, and the content checksum) and the
    environment that ran it, so a batch's records trace back to their inputs and versions."""
    from skillmotion_io.environment_stamp import stamp_dict

    source: dict[str, Any] = {"library": job.library, "id": job.asset} if job.library else {"path": job.asset}
    source["content_sha256"] = asset.trajectory.content_sha256() if asset is not None else None
    return {**record, "source": source, "environment": stamp_dict()}


def run_asset(asset: SkillAsset, job: RunJob) -> dict[str, Any]:
    """Run one episode of an asset already in memory, with ``job``'s tracker, seed and logging
    (``job.asset`` and ``job.library`` are not read)."""
    return run_assets([(asset, job)])[0]


def run_assets(items: list[tuple[SkillAsset, RunJob]], *, slots: int | None = None, threads: int = 1,
               recover: Recover | None = None) -> list[dict[str, Any]]:
    """``run_asset`` for many (asset, job) pairs: the jobs of each tracker run as one lockstep batch, routed
    ones one at a time, and recovering ones through ``recover``."""
    from skillmotion_runner.batch import DEFAULT_SLOTS, run_episodes

    items = list(items)  # the jobs as run (a segment table's tracker replaces the job's)
    out: list[dict[str, Any] | None] = [None] * len(items)
    groups: dict[tuple[str, str | None], list[int]] = {}
    notes: dict[int, str] = {}
    for i, (asset, job) in enumerate(items):
        named = table_tracker(asset, job.tracker)
        if named is not None and named != job.tracker:  # the segment table wins (SPEC.md section 5)
            notes[i] = (f"{asset.id}: its segments name tracker {named}; it runs with {named}, not "
                        f"{job.tracker} (--tracker applies to segments that name none)")
            job = replace(job, tracker=named, policy_path=None)
            items[i] = (asset, job)
        if job.recover:  # one at a time, supervised
            if recover is None:
                raise ValueError("a job that recovers runs through skillmotion_runner.recovery.recover_jobs.run_jobs")
            out[i] = recover(asset, job)
            continue
        if is_routed(asset, job.tracker):  # one at a time, handed over at the switches (skillmotion_runner.routed)
            out[i] = _routed(asset, job)
            continue
        groups.setdefault((job.tracker, job.policy_path), []).append(i)
    for (tracker, policy), idx in groups.items():
        prepared = [_episode_job(*items[i]) for i in idx]
        records = run_episodes([p[0] for p in prepared], tracker_for(tracker, policy), slots=slots or DEFAULT_SLOTS,
                               threads=threads)
        for i, (_, logs), record in zip(idx, prepared, records):
            out[i] = _job_record(items[i][1], record, logs)
    for i, note in notes.items():
        rec = out[i]
        if rec is not None:
            rec["tracker_note"] = note
    return [r for r in out if r is not None]


def table_tracker(asset: SkillAsset, default: str) -> str | None:
    """The one tracker a composed asset's segment table has it run with when it does not route (segments
    naming none run ``default``): the named one wins over ``default``; None without a table or when routed."""
    from skillmotion_runner.routing import segment_trackers

    named = segment_trackers(asset)
    ran = {n or default for n in named} if named is not None else set()
    return next(iter(ran)) if len(ran) == 1 else None


def is_routed(asset: SkillAsset, default: str) -> bool:
    """Whether ``asset``'s segments route between trackers (segments naming none run ``default``)."""
    from skillmotion_runner.routing import segment_trackers

    named = segment_trackers(asset)
    return named is not None and len({n or default for n in named}) > 1


def episode_tracker(asset: SkillAsset, job: RunJob, reference: Reference) -> Tracker:
    """The tracker of a job run one at a time: ``job``'s, or routed between the trackers ``asset``'s segments
    name, each this process's one forked (SKM803, ``RoutingError``, when one cannot be made)."""
    from skillmotion_runner.routing import RoutedTracker

    tracker: Tracker = tracker_for(job.tracker, job.policy_path)
    if is_routed(asset, job.tracker):
        tracker = RoutedTracker.for_asset(asset, reference, default=job.tracker,
                                          make=lambda n: tracker_for(n, job.policy_path if n == job.tracker
                                                                      else None).fork())
    return tracker


def job_config(job: RunJob) -> EpisodeConfig:
    """The episode settings ``job`` asks for."""
    return EpisodeConfig(seed=job.seed, joint_noise_rad=job.joint_noise_rad, perturb=job.perturb)


def _routed(asset: SkillAsset, job: RunJob) -> dict[str, Any]:
    """A routed episode (``skillmotion_runner.routed``); a tracker a segment names that cannot be made is the
    record's SKM803 error, like a bad asset's."""
    from skillmotion_io.core.errors import SkillMotionError
    from skillmotion_runner.routed import run_routed

    reference = Reference.of_asset(asset)
    try:
        tracker = episode_tracker(asset, job, reference)
    except SkillMotionError as exc:
        return load_error(job, exc)
    rrd, mcap = log_paths(job, asset.id)
    result = run_routed(reference, tracker, job_config(job), job_loggers(job, rrd, mcap))
    return supervised_record(job, result, (rrd, mcap))


def supervised_record(job: RunJob, result: Supervised, logs: tuple[Path | None, Path | None]) -> dict[str, Any]:
    """The result of a job run one at a time: the episode record and the parts its driver added."""
    out = _job_record(job, result.record, logs)
    extra = result.to_dict()
    out.update({k: extra[k] for k in ("routing", "recovery") if k in extra})
    return out


def _episode_job(asset: SkillAsset, job: RunJob) -> tuple[Any, tuple[Path | None, Path | None]]:
    """The batch driver's job for ``asset`` under ``job`` (its loggers made when it starts), and its log paths."""
    from functools import partial

    from skillmotion_runner.batch import EpisodeJob

    rrd, mcap = log_paths(job, asset.id)
    return EpisodeJob(Reference.of_asset(asset), job_config(job), make_loggers=partial(job_loggers, job, rrd, mcap)), \
        (rrd, mcap)


def job_loggers(job: RunJob, rrd: Path | None, mcap: Path | None) -> tuple[EpisodeLogger, ...]:
    """The loggers writing ``job``'s log files (their folders made)."""
    loggers: list[EpisodeLogger] = []
    if mcap is not None:
        from skillmotion_runner.logs.mcap_log import McapEpisodeLogger

        mcap.parent.mkdir(parents=True, exist_ok=True)
        loggers.append(McapEpisodeLogger(mcap))
    if rrd is not None:
        from skillmotion_runner.logs.rerun_log import RerunEpisodeLogger

        rrd.parent.mkdir(parents=True, exist_ok=True)
        loggers.append(RerunEpisodeLogger(rrd, meshes=job.meshes))
    return tuple(loggers)


def _job_record(job: RunJob, record: EpisodeRecord, logs: tuple[Path | None, Path | None]) -> dict[str, Any]:
    """The job's result: the episode record, and the log files kept by its logging policy."""
    rrd, mcap = logs
    out = record.to_dict()
    out["logs"] = {}
    keep = job.log == "all" or (job.log == "failures" and not record.success) or job.rrd or job.mcap
    for kind, path in (("rrd", rrd), ("mcap", mcap)):
        if path is None:
            continue
        if keep:
            out["logs"][kind] = str(path)
        else:
            path.unlink(missing_ok=True)
    return out
