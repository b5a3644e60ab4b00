"""Jobs that recover (``RunJob.recover``, ``skillmotion run --recover``): each runs one at a time on a
:class:`~skillmotion_runner.recovery.supervise.Supervisor`, the rest as ``skillmotion_runner.jobs`` runs them.

The runner's core does not import recovery: ``skillmotion_runner.jobs.run_jobs`` hands each recovering job
to the function it is given, and :func:`run_jobs` here gives it :func:`run_recovering`.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache
from typing import Any, cast

from skillmotion_io.model import SkillAsset
from skillmotion_runner import jobs
from skillmotion_runner.recovery.config import DEFAULT_POLICY, RECOVERY_TRACKER
from skillmotion_runner.recovery.state import Replanner
from skillmotion_runner.recovery.supervise import Supervisor
from skillmotion_runner.reference import Reference
from skillmotion_runner.trackers import Tracker

REPLANNER_GROUP = "skillmotion.replanners"  # entry points: name -> factory(library path) -> Replanner


def run_jobs(batch: list[jobs.RunJob], *, slots: int | None = None, threads: int = 1) -> list[dict[str, Any]]:
    """``skillmotion_runner.jobs.run_jobs`` with the recovering jobs among ``batch`` supervised."""
    return jobs.run_jobs(batch, slots=slots, threads=threads, recover=run_recovering)


def run_recovering(asset: SkillAsset, job: jobs.RunJob) -> dict[str, Any]:
    """One recovering episode of ``asset`` (routed where its segments say), replanned from ``job``'s library;
    a tracker or replanner that cannot be made is the record's error, like a bad asset's."""
    from skillmotion_io.core.errors import SkillMotionError

    reference = Reference.of_asset(asset)
    try:
        tracker = jobs.episode_tracker(asset, job, reference)
        library = job.replan_library or job.library
        replanner = replanner_for(library) if library else None
    except SkillMotionError as exc:
        return jobs.load_error(job, exc)
    comp = asset.semantic.provenance.composition
    plan = list(comp.plan) if comp is not None else [asset.semantic.label]
    rrd, mcap = jobs.log_paths(job, asset.id)
    policy = replace(DEFAULT_POLICY, recovery=replace(DEFAULT_POLICY.recovery, controller=job.recover_with))
    loco = recovery_tracker_for(job.recover_with)
    result = Supervisor(reference, tracker, jobs.job_config(job), jobs.job_loggers(job, rrd, mcap), policy=policy,
                        replanner=replanner, plan=plan, recovery_tracker=loco).run()
    return jobs.supervised_record(job, result, (rrd, mcap))


def recovery_tracker_for(controller: str) -> Tracker | None:
    """The LOCO tracker a recovery controller (``RecoveryConfig.controller``) may hand the robot to, this
    process's one forked for the episode; None for settling, which keeps the tracker in control."""
    return None if controller == "tracker" else jobs.tracker_for(RECOVERY_TRACKER).fork()


@lru_cache(maxsize=2)
def replanner_for(library: str) -> Replanner:
    """One replanner per process and library (its skill source is loaded once)."""
    return load_replanner(library)


def load_replanner(library: str, name: str = "library") -> Replanner:
    """The replanner registered as ``name`` in the ``skillmotion.replanners`` entry points, built on
    ``library`` (the runner does not import the composer: the application layer registers it)."""
    from importlib.metadata import entry_points
    from pathlib import Path

    from skillmotion_io.core.errors import UsageError

    found = [ep for ep in entry_points(group=REPLANNER_GROUP) if ep.name == name]
    if not found:
        raise UsageError(f"no replanner {name!r} is installed (entry-point group {REPLANNER_GROUP})", field="recover")
    return cast(Replanner, found[0].load()(Path(library)))
