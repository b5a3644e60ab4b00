"""A rollout set into a library: one job per rollout through the sources' ingest pipeline, a batch
of jobs per worker (the rollouts of a batch run in lockstep, ``skillmotion_runner.batch``)."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skillmotion_io.core.errors import SkillMotionError
from skillmotion_io.model import SkillAsset
from skillmotion_sources.rl_policy.assets import (
    admit_rollout,
    admit_rollouts,
    rollout,
    rollout_name,
    to_asset,
)
from skillmotion_sources.rl_policy.policy import DEFAULT_POLICY, cached_source
from skillmotion_sources.rl_policy.rollout_set import (
    RolloutSet,
    RolloutSpec,
    load_rollout_set,
    select_rollouts,
)
from skillmotion_sources.rl_policy.simulate import SETTLE_S, RolloutRun, simulate_many
from skillmotion_sources.source_intake import (
    Job,
    Report,
    Result,
    check_trackability_name,
    ingest,
    reason_key,
    trackability_for,
    tracking_row,
)


@dataclass(frozen=True)
class PolicyRollout:
    """A job's work: one rollout of a set, picklable (the policy is rebuilt in the worker from its name and file)."""

    spec: RolloutSpec
    policy: str = DEFAULT_POLICY
    policy_path: str | None = None
    settle_s: float = SETTLE_S


def run_rollout_job(job: Job[PolicyRollout]) -> Result:
    """Roll out, convert and admit one rollout; never raises for a rollout's own failure."""
    started = time.perf_counter()
    w = job.work
    result = Result(name=w.spec.name)
    try:
        source = cached_source(w.policy, w.policy_path)
        s = w.spec
        asset = rollout(s.schedule, s.seed, source=source, name=s.name, joint_noise_rad=s.joint_noise_rad,
                        settle_s=w.settle_s, label=s.label, aliases=s.aliases)
        result.asset = admit_rollout(asset, trackability_for(job.trackability))
    except SkillMotionError as exc:
        result.error = f"{exc.code} {exc.message}"
    except Exception as exc:  # a policy or physics bug must cost one rollout, not the set
        result.error = f"SKM701 unexpected {type(exc).__name__}: {exc}"
    result.seconds = time.perf_counter() - started
    return result


def run_rollout_jobs(jobs: list[Job[PolicyRollout]]) -> list[Result]:
    """:func:`run_rollout_job` for many jobs in one worker: the rollouts of each policy run as lockstep
    batches (``simulate_many``) and their assets pass the gate together; results in job order."""
    results = [Result(name=j.work.spec.name) for j in jobs]
    groups: dict[tuple[str, str | None, float, str | None], list[int]] = {}
    for i, j in enumerate(jobs):
        groups.setdefault((j.work.policy, j.work.policy_path, j.work.settle_s, j.trackability), []).append(i)
    for (policy, policy_path, settle_s, trackability), idx in groups.items():
        started = time.perf_counter()
        try:
            _rollout_group([jobs[i] for i in idx], [results[i] for i in idx], policy, policy_path, settle_s,
                           trackability)
        except Exception:  # a failure must cost its rollout, not the batch: run them one by one
            for i in idx:
                results[i] = run_rollout_job(jobs[i])
            continue
        for i in idx:
            results[i].seconds = (time.perf_counter() - started) / len(idx)  # the batch's time, shared
    return results


def _rollout_group(jobs: list[Job[PolicyRollout]], results: list[Result], policy: str, policy_path: str | None,
                   settle_s: float, trackability: str | None) -> None:
    source = cached_source(policy, policy_path)
    runs = [RolloutRun(j.work.spec.schedule, j.work.spec.seed, j.work.spec.joint_noise_rad) for j in jobs]
    made: list[tuple[Result, SkillAsset]] = []
    for job, result, rec in zip(jobs, results, simulate_many(source, runs, settle_s=settle_s)):
        if isinstance(rec, SkillMotionError):
            result.error = f"{rec.code} {rec.message}"
            continue
        s = job.work.spec
        made.append((result, to_asset(rec, s.schedule, source, name=rollout_name(s.schedule, s.seed, s.name),
                                      seed=s.seed, joint_noise_rad=s.joint_noise_rad, settle_s=settle_s,
                                      label=s.label, aliases=s.aliases)))
    for (result, _), asset in zip(made, admit_rollouts([a for _, a in made], trackability_for(trackability))):
        result.asset = asset


def _reason_key(reason: str) -> str:
    """A reason without its measurements, to count alike ones (``SKM510 trajectory.joint_pos``, ``fell``)."""
    if reason.startswith("the policy fell"):
        return "the policy fell"
    return reason_key(reason)


def _sections(results: list[Result]) -> dict[str, Any]:
    """The rollout report's own sections: reasons by kind, and per rollout its status, commands and speeds."""
    rows = []
    for r in results:
        row: dict[str, Any] = {"name": r.name, "seconds": round(r.seconds, 3)}
        if r.asset is None:
            row.update(status="failed", error=r.error)
        else:
            details = r.asset.semantic.provenance.details
            row.update(id=r.asset.id, status=r.asset.status, label=r.asset.semantic.label,
                       reasons=list(r.asset.execution.admission.reasons),
                       duration_s=round(r.asset.trajectory.duration_s, 3), fell=details["fell"],
                       commands=[{k: v for k, v in p.items() if k != "start_s" and (v or k == "duration_s")}
                                 for p in details["command_schedule"]],
                       achieved=details["achieved"])
            tracking = tracking_row(r.asset)
            if tracking:
                row["tracking"] = tracking
        rows.append(row)
    return {"reasons": dict(Counter(_reason_key(reason) for r in results if r.asset
                                    for reason in r.asset.execution.admission.reasons)),
            "assets": rows}


def convert_rollouts(path_or_default: str | Path | RolloutSet | None, library: str | Path, *, workers: int = 1,
                     trackability: str | None = None, only: Iterable[str] | None = None,
                     policy: str | None = None, policy_path: str | Path | None = None,
                     on_done: Callable[[Result], None] | None = None) -> Report:
    """Run a rollout set (a file, a :class:`RolloutSet` such as a plan's, or ``None``: the fixed LOCO
    set), admit each asset and add it to ``library``.

    Every asset goes through :func:`admit_rollout` (the library gate with motion checks,
    plus the fall check; ``trackability`` names a registered physical check such as
    ``twist2``). Quarantined assets are stored too, with their reasons, as the convert
    command does. ``workers > 1`` runs rollouts in processes
    (:func:`skillmotion_sources.source_intake.ingest`). Ids are deterministic, so a rerun replaces.
    """
    started = time.perf_counter()
    rset = path_or_default if isinstance(path_or_default, RolloutSet) else load_rollout_set(path_or_default)
    specs = select_rollouts(rset.rollouts, only)
    policy_name = policy or rset.policy
    check_trackability_name(trackability)
    cached_source(policy_name, str(policy_path) if policy_path else None)  # fetch the policy once, here
    jobs = [Job(PolicyRollout(spec=s, policy=policy_name, policy_path=str(policy_path) if policy_path else None,
                              settle_s=rset.settle_s), trackability=trackability) for s in specs]
    results = ingest(library, run_rollout_jobs, jobs, workers=workers, on_done=on_done,
                     batched=True)  # in set order; each worker runs a lockstep batch
    return Report(library=str(library), seconds=time.perf_counter() - started, counted_as="rollouts",
                  results=tuple(results), sections=_sections(results))
