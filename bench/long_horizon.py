"""Long-horizon composition (the CHOREO paper's Table 1) and its ablation (Table 4), end to end.

Each episode: compose a task's fixed plan with one method from the admitted library,
execute it once with the frozen tracker (same seed, same initial state), and score it
with that paper's definitions:

* a sequence succeeds only if every skill and transition completes;
* a boundary is a successful switch when it is reached (its predecessor skill completed),
  its transition completes, and execution enters the target skill (survives its first
  ``ENTER_WINDOW_S``); boundaries never attempted because of an earlier failure count as
  switch failures;
* a fall is the runner's persistent fall (the failure condition for 25 control frames);
* delta q is the mean over attempted boundaries of the largest per-control-step joint jump
  of the executed robot at the seam (inside its transition and entering the target);
* latency (reported only) is the reference time spent in transition segments.

Every episode stays in the denominator; a composition that fails is an episode failure
with its reason, never dropped.
"""

from __future__ import annotations

import hashlib
import json
import zlib
from collections import defaultdict
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

from skillmotion_bench import robustness
from skillmotion_bench.arms import ARMS, arm_config, rescore, run_arm
from skillmotion_bench.stats import rate

TRANSITION_WINDOW_STEPS = 24  # control frames at 50 Hz: the baselines' fixed transition window
ENTER_WINDOW_S = TRANSITION_WINDOW_STEPS * 0.02  # surviving this long into the target skill = entered it
METHODS = ("direct", "hermite", "stand-bridge", "motion-matching", "choreo")
VARIANTS: dict[str, dict[str, Any]] = {  # the ablation (the CHOREO paper's Table 4): CHOREO with one part switched off
    "choreo": {},
    "no-continuity": {"continuity": False},
    "no-compatibility": {"compatibility": False},
    "no-bridge-validation": {"bridge_validation": False},
}
TRANSITION_KINDS = ("seam", "bridge", "blend", "cut")
# further CHOREO rows: CHOREO composing for declared conditions other than the protocol's (every other CHOREO row
# declares the protocol's perturbation profile, ``compose --conditions``)
CHOREO_ROWS: dict[str, dict[str, Any]] = {"choreo-nominal": {"conditions": "nominal"}}
VERIFIED = "choreo+verify"  # CHOREO checking close or unproven candidates by simulation (up to VERIFY_CANDIDATES)
VERIFY_CANDIDATES = 3


@dataclass(frozen=True, kw_only=True)
class EpisodeJob:
    task_id: str
    plan: tuple[str, ...]
    method: str  # composition method
    variant: str  # "method" for Table 1, an ablation variant name for Table 4
    library: str
    tracker: str = "twist2"
    seed: int = 0
    rrd_dir: str | None = None  # where an .rrd of a failed episode goes
    assets: tuple[str, ...] | None = None  # the fixed-asset protocol: one asset id per plan step
    perturb: str = "nominal"  # the runner's perturbation profile
    joint_noise_rad: float = 0.0  # std of the initial joint noise (repeated trials)

    @property
    def key(self) -> str:
        key = f"{self.variant}|{self.task_id}|{self.tracker}|{self.seed}" + ("|fixed" if self.assets else "")
        key += "" if self.perturb == "nominal" else f"|{self.perturb}"
        return key + (f"|n{self.joint_noise_rad:g}" if self.joint_noise_rad else "")

    @property
    def episode_seed(self) -> int:
        """The runner's seed: the trial seed itself in the nominal noise-free protocol (its records
        predate this), else drawn from (task, trial seed), so every method of a task meets the same
        initial noise and perturbations while different tasks meet different ones."""
        if self.perturb == "nominal" and not self.joint_noise_rad:
            return self.seed
        return zlib.crc32(f"{self.task_id}:{self.seed}".encode()) & 0x7FFFFFFF


def bench_config(variant: str):
    from skillmotion_composer.config import DEFAULT_CONFIG

    window = TRANSITION_WINDOW_STEPS * 0.02
    cfg = replace(DEFAULT_CONFIG, hermite_window_s=window, fixed_seam_s=window,
                  seam=replace(DEFAULT_CONFIG.seam, min_s=window))
    if variant == VERIFIED:
        cfg = replace(cfg, verify=replace(cfg.verify, candidates=VERIFY_CANDIDATES))
    if variant in ARMS:  # CHOREO with routing or recovery (skillmotion_bench.arms)
        return arm_config(variant, cfg)
    return replace(cfg, **VARIANTS.get(variant, {}))


def bench_composer(variant: str, tracker: str, conditions: str = "nominal"):
    """The variant's composer settings for ``tracker``, executing under ``conditions`` (the protocol's
    perturbation profile, which CHOREO declares unless the row says otherwise), and the simulation verifier
    it asks for (or None)."""
    config = replace(bench_config(variant), tracker=tracker, conditions=conditions)
    config = replace(config, **CHOREO_ROWS.get(variant, {}))
    if config.verify.candidates <= 0:
        return config, None
    from skillmotion_composer.transition_verifier import load_verifier

    return config, load_verifier()


@lru_cache(maxsize=2)
def _source(library: str):
    from skillmotion_composer.library_source import SkillSource
    from skillmotion_io.library.store import Library

    with Library(library) as lib:
        return SkillSource.from_library(lib)


def _boundaries(plan: tuple[str, ...], comp: Any, segments: list[dict], fail_t: float | None) -> list[dict]:
    """Score each planned boundary from the composition's segment table and the run's segment outcomes."""
    from skillmotion_runner.safety import SafetyMetrics

    skills = [i for i, s in enumerate(comp.segments) if s.kind == "skill"]
    out = []
    for b in range(len(plan) - 1):
        if b + 1 >= len(skills):
            break
        p, s = skills[b], skills[b + 1]
        trans = list(range(p + 1, s))
        pred, succ = segments[p], segments[s]
        reached = pred["completed"]
        transition_done = reached and all(segments[i]["completed"] for i in trans)
        enter_until = min(succ["start_s"] + ENTER_WINDOW_S, succ["end_s"])
        entered = transition_done and (fail_t is None or fail_t > enter_until)
        dqs = [segments[i]["dq_max"] for i in trans] + [succ["entry_dq"]] + [segments[i]["entry_dq"] for i in trans]
        dqs = [d for d in dqs if d is not None]
        safety = SafetyMetrics.merge([SafetyMetrics.from_dict(segments[i].get("safety")) for i in trans]
                                     + [SafetyMetrics.from_dict(succ.get("entry_safety"))]) if reached else None
        fall_here = (fail_t is not None and reached and not entered)
        latency = sum(comp.segments[i].end_frame - comp.segments[i].start_frame for i in trans) / 30.0
        cb = comp.boundaries[b]
        out.append({"index": b, "decision": cb.decision, "d": cb.d, "seam_s": cb.seam_s, "half_life_s": cb.half_life_s,
                    "risk": cb.risk, "reached": bool(reached),
                    "transition_completed": bool(transition_done), "entered": bool(entered),
                    "success": bool(entered), "dq_exec": max(dqs) if (dqs and reached) else None,
                    "latency_s": latency, "fall_attributed": bool(fall_here),
                    "start_s": pred["end_s"], "enter_s": succ["start_s"],
                    "safety": safety.to_dict() if safety else None})
    return out


def run_job(job: EpisodeJob, configure: Callable[[Any], Any] | None = None) -> dict[str, Any]:
    """One episode's record (never raises: a composition or runtime failure is a recorded failure)."""
    return run_jobs([job], configure)[0]


def run_jobs(jobs: list[EpisodeJob], configure: Callable[[Any], Any] | None = None) -> list[dict[str, Any]]:
    """Records of many jobs in one worker: each composed here, the episodes of each tracker run as one
    lockstep batch (``skillmotion_runner.batch``), each record the one its job gets alone; in job order.
    ``configure``: changes the variant's composer settings (a study's, e.g. ``bench/studies/bridge_trial.py``; the
    benchmark itself passes none)."""
    from skillmotion_runner.batch import EpisodeJob as BatchJob
    from skillmotion_runner.batch import run_episodes
    from skillmotion_runner.jobs import tracker_for

    composed = [_compose(job, configure) for job in jobs]
    by_tracker: dict[str, list[int]] = {}
    batch_jobs: dict[int, BatchJob] = {}
    for i, (job, c) in enumerate(zip(jobs, composed)):
        if c.episode is not None and job.variant in ARMS:  # the supervisor's single-episode path
            config = _settings(job, configure)[0]
            done = run_arm(job.variant, c.composed.asset, c.source, config, c.episode[1], job.tracker)
            if done.get("error"):
                c.record.update(success=False, fell=False, error=done["error"], progress=0.0)
                continue
            from skillmotion_runner.records import EpisodeRecord

            _episode_record(replace(job, rrd_dir=None), c, EpisodeRecord.from_dict(done))  # no plain re-run
            rescore(c.record, done)
            continue
        if c.episode is not None:
            by_tracker.setdefault(job.tracker, []).append(i)
            batch_jobs[i] = BatchJob(*c.episode)
    for tracker, idx in by_tracker.items():
        episodes = run_episodes([batch_jobs[i] for i in idx], tracker_for(tracker))
        for i, ep in zip(idx, episodes):
            _episode_record(jobs[i], composed[i], ep)
    return [c.record for c in composed]


@dataclass
class _Composed:
    record: dict[str, Any]
    started: float
    composed: Any = None
    source: Any = None
    episode: tuple[Any, Any] | None = None  # (reference, episode config) when there is one to run


def _settings(job: EpisodeJob, configure: Callable[[Any], Any] | None) -> tuple[Any, Any]:
    """The job's composer settings (changed by ``configure`` where given) and its verifier."""
    config, verifier = bench_composer(job.variant, job.tracker, job.perturb)
    return (configure(config) if configure is not None else config), verifier


def _compose(job: EpisodeJob, configure: Callable[[Any], Any] | None = None) -> _Composed:
    """The job's record so far and its composed reference (or the composition's failure, recorded)."""
    import time

    from skillmotion_composer.api import compose_labels
    from skillmotion_runner.episode_config import EpisodeConfig
    from skillmotion_runner.perturb import perturbation_profile
    from skillmotion_runner.reference import Reference

    started = time.perf_counter()
    record: dict[str, Any] = {"key": job.key, "task_id": job.task_id, "plan": list(job.plan), "method": job.method,
                              "variant": job.variant, "tracker": job.tracker, "seed": job.seed}
    if job.perturb != "nominal" or job.joint_noise_rad:
        perturbation_profile(job.perturb)  # an unknown profile is the caller's error, not an episode failure
        record.update(perturb=job.perturb, joint_noise_rad=job.joint_noise_rad, episode_seed=job.episode_seed)
    if job.assets:
        record["fixed_assets"] = list(job.assets)
    try:
        source = _source(job.library)
        config, verifier = _settings(job, configure)
        # the ablation's unvalidated variant executes whatever is built, invalid or not, and records what broke
        unvalidated = not config.bridge_validation
        composing = time.perf_counter()
        composed = compose_labels(list(job.plan), source, method="choreo" if job.method in CHOREO_ROWS else job.method,
                                  config=config, verifier=verifier, validate=not unvalidated,
                                  fixed_assets=dict(zip(job.plan, job.assets)) if job.assets else None)
        record["compose_s"] = time.perf_counter() - composing
    except Exception as exc:  # a plan the method cannot compose is an episode failure, kept in the denominator
        record.update(success=False, fell=False, error=f"composition failed: {type(exc).__name__}: {exc}",
                      boundaries=[{"index": i, "reached": i == 0, "transition_completed": False, "entered": False,
                                   "success": False, "dq_exec": None, "latency_s": None, "fall_attributed": False,
                                   "decision": None, "d": None, "safety": None} for i in range(len(job.plan) - 1)],
                      progress=0.0, wall_s=time.perf_counter() - started)
        return _Composed(record, started)
    if unvalidated:
        from skillmotion_bench.bounds import broken_bounds

        record["broken_bounds"] = broken_bounds(composed, config, source.embodiment)
    episode_config = EpisodeConfig(seed=job.episode_seed, joint_noise_rad=job.joint_noise_rad, perturb=job.perturb)
    return _Composed(record, started, composed, source, (Reference.of_asset(composed.asset), episode_config))


def _episode_record(job: EpisodeJob, c: _Composed, ep: Any) -> None:
    """Complete the job's record from its episode (and a recording of it when it failed)."""
    import time

    assert c.episode is not None
    asset, source, record = c.composed.asset, c.source, c.record
    comp = asset.semantic.provenance.composition
    segments = [asdict(s) for s in ep.segments]
    fail_t = ep.fall_time
    runtime = ep.fall_cause if ep.fall_cause and ("diverged" in ep.fall_cause or "non-finite" in ep.fall_cause) \
        else None
    record.update(
        success=bool(ep.success), fell=not ep.success and runtime is None, runtime_failure=runtime,
        fall_time=ep.fall_time,
        fall_cause=ep.fall_cause, duration_s=ep.duration_s, reference_duration_s=ep.reference_duration_s,
        mean_joint_error=ep.mean_joint_error, composed_sha256=asset.trajectory.content_sha256(),
        assets={aid: _sha(source, aid) for aid in dict.fromkeys(asset.semantic.provenance.parents)},
        boundaries=_boundaries(job.plan, comp, segments, fail_t),
        ref_dq_seam_mean=c.composed.metrics["dq_seam_mean"],
        progress=sum(s["completed"] for s in segments if s["kind"] == "skill") / len(job.plan),
        wall_s=time.perf_counter() - c.started)
    if not ep.success and job.rrd_dir:
        record["rrd"] = _failure_recording(job, *c.episode)


def _sha(source: Any, asset_id: str) -> str | None:
    for clips in source.clips.values():
        for c in clips:
            if c.id == asset_id:
                return c.asset.trajectory.content_sha256()
    return source.standing.asset.trajectory.content_sha256() if source.standing and source.standing.id == asset_id \
        else None


def _failure_recording(job: EpisodeJob, ref: Any, config: Any) -> str:
    """Run the same (deterministic) episode again with a Rerun logger, for a person to look at."""
    from skillmotion_runner.execute import run_episode
    from skillmotion_runner.jobs import tracker_for
    from skillmotion_runner.logs.rerun_log import RerunEpisodeLogger

    name = hashlib.sha256(job.key.encode()).hexdigest()[:10]
    assert job.rrd_dir is not None  # called only for jobs that keep failure recordings
    path = Path(job.rrd_dir) / f"{job.variant}__{job.task_id}__{name}.rrd"
    path.parent.mkdir(parents=True, exist_ok=True)
    run_episode(ref, tracker_for(job.tracker), config, (RerunEpisodeLogger(path),))
    return str(path)


# ---------------------------------------------------------------------------- aggregation
def summarise(records: list[dict], variants: list[str]) -> dict[str, Any]:
    by = defaultdict(list)
    for r in records:
        by[r["variant"]].append(r)
    table = {}
    for v in variants:
        recs = by.get(v, [])
        lengths = sorted({len(r["plan"]) for r in recs})
        per_len = {str(L): rate(sum(r["success"] for r in recs if len(r["plan"]) == L),
                                sum(1 for r in recs if len(r["plan"]) == L)) for L in lengths}
        bounds = [b for r in recs for b in r["boundaries"]]
        planned = sum(len(r["plan"]) - 1 for r in recs)
        attempted = [b for b in bounds if b["reached"]]
        dq = [b["dq_exec"] for b in attempted if b["dq_exec"] is not None]
        lat = [b["latency_s"] for b in attempted if b["latency_s"] is not None]
        table[v] = {
            "episodes": len(recs), "sr": rate(sum(r["success"] for r in recs), len(recs)), "sr_by_length": per_len,
            "switch_sr": rate(sum(b["success"] for b in bounds), planned),
            "fall_rate": rate(sum(bool(r.get("fell")) for r in recs), len(recs)),
            "composition_failures": sum(1 for r in recs if r.get("error")),
            "runtime_failures": sum(1 for r in recs if r.get("runtime_failure")),
            "delta_q": sum(dq) / len(dq) if dq else None,
            "latency_s": sum(lat) / len(lat) if lat else None,
            "hazard": rate(sum(b["fall_attributed"] for b in attempted), len(attempted)),
            "wall_s": sum(r.get("wall_s", 0.0) for r in recs),
            "by_kind": by_kind(attempted, len(bounds)),
            "compose_ms_per_boundary": _compose_ms(recs),
        }
    robustness.extend(table, by)
    ref_variant = "choreo" if "choreo" in variants else variants[-1]
    return {"table": table, "paired": robustness.paired(by, variants, ref_variant)}


def by_kind(attempted: list[dict], planned: int) -> dict[str, dict[str, Any]]:
    """Per transition kind chosen: its share of the attempted boundaries and its boundary hazard (falls
    attributed to the boundary over boundaries of that kind attempted), with Wilson intervals."""
    kinds = sorted({str(b.get("decision")) for b in attempted})
    return {k: {"share": rate(sum(1 for b in attempted if str(b.get("decision")) == k), len(attempted)),
                "hazard": rate(sum(1 for b in attempted if str(b.get("decision")) == k and b["fall_attributed"]),
                               sum(1 for b in attempted if str(b.get("decision")) == k))} for k in kinds}


def _compose_ms(records: list[dict]) -> float | None:
    """Mean composition time per planned boundary, in ms (records that time their composition)."""
    timed = [r for r in records if r.get("compose_s") is not None and len(r["plan"]) > 1]
    if not timed:
        return None
    return 1000.0 * sum(r["compose_s"] for r in timed) / sum(len(r["plan"]) - 1 for r in timed)


def check_records(records: list[dict], variants: list[str], tasks: list[dict], *,
                  trackers: list[str] | None = None, seeds: list[int] | None = None) -> list[str]:
    """Problems with a record set: missing or duplicate (variant, task, tracker, seed) episodes, hidden
    runtime failures. Without ``trackers`` and ``seeds`` each (variant, task) is expected once."""
    problems = []
    expected: list[tuple[Any, ...]]
    key: Callable[[dict], tuple[Any, ...]]
    if trackers is None and seeds is None:
        expected = [(v, t["id"]) for v in variants for t in tasks]
        key = lambda r: (r["variant"], r["task_id"])  # noqa: E731
    else:
        expected = [(v, t["id"], tr, sd) for v in variants for t in tasks for tr in (trackers or ["twist2"])
                    for sd in (seeds or [0])]
        key = lambda r: (r["variant"], r["task_id"], r["tracker"], r["seed"])  # noqa: E731
    seen: dict[tuple, int] = defaultdict(int)
    for r in records:
        seen[key(r)] += 1
    for pair in expected:
        if seen.get(pair, 0) != 1:
            problems.append(f"{' '.join(str(x) for x in pair)}: {seen.get(pair, 0)} records")
    for r in records:
        cause = r.get("fall_cause") or ""
        if r.get("fell") and ("diverged" in cause or "non-finite" in cause):
            problems.append(f"{r['variant']} {r['task_id']}: a runtime failure counted as a fall ({cause})")
        if not r.get("success") and not r.get("fell") and not r.get("runtime_failure") and not r.get("error"):
            problems.append(f"{r['variant']} {r['task_id']}: a failure with no recorded cause")
    return problems


def load_records(path: Path) -> list[dict]:
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        if line.strip():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue  # a line cut by a killed run: that episode is simply run again
    return out
