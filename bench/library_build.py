"""A benchmark library at the CHOREO paper's scale: at least 3,000 admitted assets, every one through the gate.

The paper's benchmark library holds 2,950 assets. ``skillmotion bench library --scale paper``
builds one of at least 3,000 admitted assets from the three kinds of source, each asset through
the physical admission gate (TWIST2 executes it and its exit):

1. the real clips of the motion folder, segmented into skill-sized pieces (as the benchmark
   library of :func:`skillmotion_bench.driver.ensure_library` is), and the standing asset;
2. the fixed LOCO rollout set (its labels are the long-horizon manifest's locomotion labels)
   and a seeded plan drawn from the wide schedule grammar (:mod:`skillmotion_sources.rl_policy.schedule_plan`);
3. samples of the generative model for every label it knows, in rounds of seeds until the
   library holds the target number of admitted assets.

Every stage runs its jobs through the sources' ingest pipeline (the shared executor, results
committed in batches), and skips what the library already holds: a killed build is rerun with
the same command and continues. The summary counts assets by source from the library itself,
so a resumed build reports the whole library, and says whether every label of the
long-horizon manifest is served.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from skillmotion_bench.tasks import MANIFEST, load_manifest
from skillmotion_io.core.errors import UsageError
from skillmotion_io.executor import default_workers

GATE = "twist2"  # the physical check every asset passes (the paper's admission)
USABLE = ("admitted", "repaired")


@dataclass(frozen=True)
class Scale:
    """How much of each source a build takes.

    ``motion_files``: files of the motion folder (None: all; otherwise that many, evenly spread
    over the sorted list); ``fixed_set``: the fixed LOCO rollout set; ``rollouts``: wide-plan
    rollouts; ``per_label``: generative samples per label and round; ``target``: admitted assets
    to reach with further generative rounds (at most ``max_rounds`` in all; 0: one round).
    """

    name: str
    motion_files: int | None
    fixed_set: bool
    rollouts: int
    per_label: int
    target: int = 0
    max_rounds: int = 1
    gen_labels: tuple[str, ...] | None = None  # None: every label the model knows
    plan_seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "motion_files": self.motion_files, "fixed_set": self.fixed_set,
                "rollouts": self.rollouts, "per_label": self.per_label, "target": self.target,
                "max_rounds": self.max_rounds, "gen_labels": list(self.gen_labels) if self.gen_labels else None,
                "plan_seed": self.plan_seed}


SCALES = {
    # ~410 segmented clips + 1 + 55 + 1,500 rollouts + 12 labels x 150 samples per round (~78 % admitted)
    "paper": Scale("paper", motion_files=None, fixed_set=True, rollouts=1500, per_label=150, target=3000,
                   max_rounds=4),
    # about a hundred assets: a measurement of the build's cost per admitted asset
    "small": Scale("small", motion_files=8, fixed_set=False, rollouts=40, per_label=3),
}


def scale_named(name: str) -> Scale:
    if name not in SCALES:
        raise UsageError(f"unknown library scale {name!r} (known: {', '.join(SCALES)})", field="scale")
    return SCALES[name]


# ---------------------------------------------------------------------------- library facts
def _present(lib: Path) -> set[str]:
    """Ids already in the library (admitted or not: a quarantined asset was judged, it is not redone)."""
    from skillmotion_io.library.store import Library, holds_index

    if not holds_index(lib):
        return set()
    with Library(lib) as library:
        return set(library.ids())


def library_counts(lib: Path) -> dict[str, Any]:
    """Assets by source kind (admitted: admitted or repaired; rejected: quarantined) and the labels served."""
    from skillmotion_io.library.store import Library

    by: dict[str, Counter] = {}
    labels: set[str] = set()
    with Library(lib) as library:
        for i in library.ids():
            meta = library.entry(i).metadata
            kind = meta["semantic"]["provenance"]["source_kind"]
            usable = library.entry(i).status in USABLE
            by.setdefault(kind, Counter())["admitted" if usable else "rejected"] += 1
            if usable:
                labels.add(meta["semantic"]["label"])
    sources = {k: {"admitted": c["admitted"], "rejected": c["rejected"], "total": c["admitted"] + c["rejected"]}
               for k, c in sorted(by.items())}
    return {"by_source": sources, "admitted": sum(s["admitted"] for s in sources.values()),
            "rejected": sum(s["rejected"] for s in sources.values()), "labels": sorted(labels)}


def manifest_check(labels: Sequence[str], manifest: Path = MANIFEST) -> dict[str, Any]:
    """Whether every label the long-horizon manifest plans is served by an admitted asset."""
    wanted = sorted({lab for t in load_manifest(manifest) for lab in t["plan"]})
    missing = sorted(set(wanted) - set(labels))
    return {"path": manifest.name, "labels": len(wanted), "served": not missing, "missing": missing}


# ---------------------------------------------------------------------------- stages
def _bar(total: int, desc: str, unit: str) -> tqdm:
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=not sys.stderr.isatty() or total < 1)


def _clock() -> tuple[float, float]:
    """Wall seconds, and CPU seconds of this process and its finished workers (each stage's pool is
    joined when the stage ends, so a stage's CPU time does not depend on what else loads the machine)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.perf_counter(), me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _stage(jobs: int, skipped: int, started: tuple[float, float], outcomes: Counter,
           **extra: Any) -> dict[str, Any]:
    wall, cpu = (now - then for now, then in zip(_clock(), started))
    return {"jobs": jobs, "skipped": skipped, "seconds": round(wall, 3), "cpu_seconds": round(cpu, 3),
            **{k: outcomes.get(k, 0) for k in ("admitted", "repaired", "quarantined", "failed")}, **extra}


def motion_files(motions: Path | Sequence[Path], limit: int | None) -> list[Any]:
    """The motion files a build converts (as the directory walk finds them: a README is skipped, not
    failed): all of them, or ``limit`` files of a known format spread evenly over the sorted list."""
    from skillmotion_io.converters.detect import claimed_formats
    from skillmotion_io.ingest.convert_job import expand_sources

    roots = [motions] if isinstance(motions, Path) else list(motions)
    files, missing = expand_sources([str(p) for p in roots])
    if missing:
        raise UsageError(f"no such motion file or folder: {missing[0]}", path=missing[0], field="motions")
    if limit is None or limit >= len(files):
        return files
    clips = sorted((f for f in files if claimed_formats(f.path)), key=lambda f: str(f.path))
    return [clips[round(i * (len(clips) - 1) / max(limit - 1, 1))] for i in range(min(limit, len(clips)))]


def _motions(lib: Path, files: list[Any], workers: int, tick: Callable[[], None]) -> dict[str, Any]:
    from skillmotion.pipeline import DEFAULT_SEGMENT_S
    from skillmotion_io.ingest.convert_library import convert_sources

    started = _clock()
    bar = _bar(len(files), "motion files", "file")

    def done(result: Any) -> None:
        bar.update(1)
        tick()

    try:
        report = convert_sources(files, lib, segment_range=DEFAULT_SEGMENT_S, trackability=GATE, workers=workers,
                                 on_start=lambda todo: bar.update(len(files) - todo), on_done=done)
    finally:
        bar.close()
    outcomes = Counter({k: report[k] for k in ("admitted", "repaired", "quarantined")})
    outcomes["failed"] = len(report["failed"])
    unchanged = report["files_unchanged"]
    return _stage(len(files) - unchanged, unchanged, started, outcomes, files=len(files),
                  skipped_files=len(report["skipped"]), failures=report["failed"][:20])


def _standing(lib: Path) -> dict[str, Any]:
    from skillmotion.pipeline import add_standing
    from skillmotion_io.motion.standing import STANDING_ID

    started = _clock()
    if STANDING_ID in _present(lib):
        return _stage(0, 1, started, Counter())
    return _stage(1, 0, started, Counter([add_standing(lib).status]))


def _rollouts(lib: Path, rset: Any, workers: int, tick: Callable[[], None], desc: str) -> dict[str, Any]:
    """The set's rollouts not yet in the library, through :func:`skillmotion_sources.rl_policy.convert_rollouts`."""
    from skillmotion_sources.rl_policy import convert_rollouts

    started = _clock()
    have = _present(lib)
    prefix = f"rl/{rset.policy}/"
    todo = tuple(s for s in rset.rollouts if prefix + s.name not in have)
    bar = _bar(len(todo), desc, "rollout")

    def done(result: Any) -> None:
        bar.update(1)
        tick()

    try:
        report = convert_rollouts(replace(rset, rollouts=todo), lib, workers=workers, trackability=GATE,
                                  on_done=done) if todo else None
    finally:
        bar.close()
    outcomes = report.counts() if report else Counter()
    failures = [{"name": r.name, "error": r.error} for r in (report.results if report else []) if r.asset is None]
    return _stage(len(todo), len(rset.rollouts) - len(todo), started, outcomes, failures=failures[:20])


def _generative(lib: Path, scale: Scale, workers: int, tick: Callable[[], None],
                enough: Callable[[], bool]) -> dict[str, Any]:
    """Rounds of samples (seed 0, 1, ...) for every label, admitted in jobs, until ``enough()`` or the last round."""
    from skillmotion_sources import generative
    from skillmotion_sources.source_intake import Job, ingest, status_counts

    started = _clock()
    gen = generative.load_diffusion(None)
    labels = list(scale.gen_labels or gen.labels)
    outcomes: Counter = Counter()
    jobs = skipped = 0
    rounds: list[int] = []
    failures: list[dict[str, str]] = []
    for seed in range(scale.max_rounds):
        if seed > 0 and enough():
            break
        rounds.append(seed)
        have = _present(lib)
        assets, failed = generative.generate_labels(gen, labels, scale.per_label, seed)
        failures += [{"label": f["label"], "seed": str(seed), "error": f["error"]} for f in failed]
        todo = [Job(a, trackability=GATE) for a in assets if a.id not in have]
        jobs, skipped = jobs + len(todo), skipped + len(assets) - len(todo)
        bar = _bar(len(todo), f"generative round {seed}", "sample")

        def done(result: Any, bar: tqdm = bar) -> None:
            bar.update(1)
            tick()

        try:
            outcomes += status_counts(ingest(lib, generative.run_admit_job, todo, workers=workers, on_done=done))
        finally:
            bar.close()
    outcomes["failed"] += len(failures)
    return _stage(jobs, skipped, started, outcomes, labels=len(labels), rounds=rounds, failures=failures[:20])


def paper_estimate_s(stages: dict[str, Any], paper_jobs: dict[str, int], key: str = "seconds") -> float | None:
    """The paper-scale build's seconds (``key``: wall ``seconds`` or ``cpu_seconds``) at this run's
    seconds per job of each stage (motion files, rollouts, generative samples); None when this run
    ran no job of a stage."""
    per = {"motions": [stages["motions"]], "generative": [stages["generative"]],
           "rollouts": [stages[k] for k in ("rollouts_fixed", "rollouts_wide") if k in stages]}
    ran = {k: [s for s in v if s["jobs"]] for k, v in per.items()}
    if not all(ran.values()):
        return None
    rate = {k: sum(s[key] for s in v) / sum(s["jobs"] for s in v) for k, v in ran.items()}
    return round(sum(rate[k] * paper_jobs[k] for k in paper_jobs), 1)


# ---------------------------------------------------------------------------- the build
def build_library(scale: Scale, out: Path, motions: Path | Sequence[Path], *, workers: int | None = None,
                  manifest: Path = MANIFEST, on_job: Callable[[], None] | None = None) -> dict[str, Any]:
    """Build (or continue building) the library ``out/library.skm-lib`` at ``scale``; returns the summary.

    ``on_job`` is called after each finished job (a file, a rollout, a sample). The summary
    (also written to ``out/library_build.json``) holds this run's stages, the library's assets
    by source, whether the target was met, seconds per asset admitted by this run, and the
    manifest check.
    """
    from skillmotion_io.atomic import write_bytes_atomic
    from skillmotion_sources.rl_policy import load_rollout_set
    from skillmotion_sources.rl_policy.schedule_plan import RolloutPlan

    started = time.perf_counter()
    load_before = os.getloadavg()[0]
    n = workers or default_workers()
    files = motion_files(motions, scale.motion_files)
    plan = RolloutPlan("wide", count=scale.rollouts, seed=scale.plan_seed) if scale.rollouts else None
    out.mkdir(parents=True, exist_ok=True)
    lib = out / "library.skm-lib"
    from skillmotion_io.library.store import holds_index

    before = library_counts(lib)["admitted"] if holds_index(lib) else 0
    tick = on_job or (lambda: None)
    stages: dict[str, Any] = {"motions": _motions(lib, files, n, tick), "standing": _standing(lib)}
    if scale.fixed_set:
        stages["rollouts_fixed"] = _rollouts(lib, load_rollout_set(), n, tick, "fixed LOCO set")
    if plan is not None:
        stages["rollouts_wide"] = _rollouts(lib, plan.rollout_set(), n, tick, "wide plan")
    stages["generative"] = _generative(lib, scale, n, tick,
                                       enough=lambda: library_counts(lib)["admitted"] >= scale.target)
    counts = library_counts(lib)
    seconds = time.perf_counter() - started
    new = counts["admitted"] - before
    summary = {
        "scale": scale.to_dict(), "library": str(lib), "gate": GATE, "workers": n, "seconds": round(seconds, 3),
        "plan": plan.to_dict() if plan else None, "stages": stages,
        "assets": {k: counts[k] for k in ("by_source", "admitted", "rejected")},
        "labels_served": len(counts["labels"]), "target": scale.target,
        "target_met": counts["admitted"] >= scale.target, "admitted_this_run": new,
        "seconds_per_admitted": round(seconds / new, 4) if new > 0 else None,
        "manifest": manifest_check(counts["labels"], manifest),
        "machine": {"cpus": os.cpu_count(), "load_average_start": round(load_before, 2),
                    "load_average_end": round(os.getloadavg()[0], 2)},
    }
    if scale.name != "paper":
        paper = SCALES["paper"]
        jobs = {"motions": len(motion_files(motions, None)), "generative": paper.per_label * stages["generative"]["labels"],
                "rollouts": len(load_rollout_set().rollouts) * paper.fixed_set + paper.rollouts}
        cpu = paper_estimate_s(stages, jobs, "cpu_seconds")
        summary["paper_estimate"] = {"jobs": jobs, "seconds_at_this_load": paper_estimate_s(stages, jobs),
                                     "cpu_seconds": cpu, "seconds_on_idle_cores": round(cpu / n, 1) if cpu else None}
    write_bytes_atomic(out / "library_build.json", (json.dumps(summary, indent=1) + "\n").encode())
    return summary


# ---------------------------------------------------------------------------- the command
def markdown(summary: dict[str, Any], command: str) -> str:
    """The build's report: assets by source, this run's stages, the manifest check."""
    a, m = summary["assets"], summary["manifest"]
    lines = [f"# Benchmark library, scale {summary['scale']['name']}", "", f"Command: `{command}`  ",
             f"Commit: `{summary.get('commit', 'unknown')}`  ",
             f"Gate: `--check-tracking {summary['gate']}` on every asset; {summary['workers']} workers; this run "
             f"{summary['seconds']:.0f} s for {summary['admitted_this_run']} newly admitted assets"
             + (f" ({summary['seconds_per_admitted']:.2f} s each)" if summary["seconds_per_admitted"] else ""), "",
             "| source | admitted | rejected | total |", "|---|---|---|---|"]
    lines += [f"| {k} | {s['admitted']} | {s['rejected']} | {s['total']} |" for k, s in a["by_source"].items()]
    lines += [f"| total | {a['admitted']} | {a['rejected']} | {a['admitted'] + a['rejected']} |", "",
              "| stage | jobs run | skipped (already built) | admitted | repaired | quarantined | failed | s |",
              "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {k} | {s['jobs']} | {s['skipped']} | {s['admitted']} | {s['repaired']} | {s['quarantined']} | "
              f"{s['failed']} | {s['seconds']:.0f} |" for k, s in summary["stages"].items()]
    mach = summary["machine"]
    lines += ["", f"Machine: {mach['cpus']} CPUs, load average {mach['load_average_start']} at the start and "
              f"{mach['load_average_end']} at the end (other jobs share the machine: times are upper bounds)."]
    est = summary.get("paper_estimate") or {}
    if est.get("seconds_at_this_load"):
        j = est["jobs"]
        lines += [f"The paper-scale build (`skillmotion bench library --scale paper`: {j['motions']} motion files, "
                  f"{j['rollouts']} rollouts, {j['generative']} generative samples in its first round) at this "
                  f"run's seconds per job of each stage: about {est['seconds_at_this_load'] / 60:.0f} min at this "
                  f"load; from CPU seconds per job, about {est['seconds_on_idle_cores'] / 60:.0f} min on "
                  f"{summary['workers']} otherwise idle cores."]
    target = summary["target"]
    lines += ["", (f"Target of {target} admitted assets: {'met' if summary['target_met'] else 'NOT met'}. "
                   if target else "") + f"{summary['labels_served']} labels served; the long-horizon manifest's "
              f"{m['labels']} labels: " + ("all served." if m["served"] else
                                           f"{len(m['missing'])} not served ({', '.join(m['missing'][:8])})."), ""]
    return "\n".join(lines)


def run(args: Any) -> dict[str, Any]:
    """``skillmotion bench library``: build (or continue) the library of ``--scale`` under ``--out``."""
    from skillmotion_bench.driver import _git_commit
    from skillmotion_io.atomic import write_bytes_atomic

    scale = scale_named(args.scale)
    summary = build_library(scale, Path(args.out) / f"library_{scale.name}", Path(args.motions),
                            workers=args.workers, manifest=Path(args.manifest))
    report_dir = Path(args.results)
    report_dir.mkdir(parents=True, exist_ok=True)
    command = " ".join(["skillmotion", "bench", "library", *sys.argv[3:]]) if len(sys.argv) > 2 \
        else f"skillmotion bench library --scale {scale.name}"
    from skillmotion_bench import provenance

    summary = {"command": command, "commit": _git_commit(), **summary,
               **provenance.report_stamp(Path(args.out) / f"library_{scale.name}" / "library.skm-lib")}
    write_bytes_atomic(report_dir / f"library_{scale.name}.md", markdown(summary, command).encode())
    write_bytes_atomic(report_dir / f"library_{scale.name}.json", (json.dumps(summary, indent=1) + "\n").encode())
    return {"report": str(report_dir / f"library_{scale.name}.md"), **summary}
