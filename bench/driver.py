"""Running the CHOREO paper's experiments: the benchmark library, resumable episode batches, reports.

The benchmark library is every file of ../shared/motions converted with segmentation
(skill-sized pieces) and the physical trackability gate, the standing bridge asset and
the RL-policy rollouts and the generative model's samples (gated too), built once under the
output folder and reused. Episodes are JSON lines appended as they finish,
so a killed run resumes where it stopped; each record carries the seed, the tracker
and the checksums of the composed reference and of every asset in it.
"""

from __future__ import annotations

import json
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from skillmotion_bench import long_horizon as lh
from skillmotion_bench import paper, provenance
from skillmotion_bench import protocol as protocol_mod
from skillmotion_bench import tasks as task_mod
from skillmotion_bench.arms import ARMS, recovery_markdown, recovery_rates, routing_markdown, routing_summary
from skillmotion_bench.report import long_horizon_markdown, plots, v2_markdown

REPO = Path(__file__).resolve().parents[1]
DEFAULT_MOTIONS = REPO.parent / "shared" / "motions"
RESULTS = REPO / "bench" / "results"
EPISODES_PER_TASK = 16  # episodes per executor task: one full lockstep batch (skillmotion_runner.batch)


def _git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def benchmark_library(args: Any) -> Path:
    return Path(args.library) if getattr(args, "library", None) else ensure_library(Path(args.out), Path(args.motions))


def ensure_library(out: Path, motions: Path, *, rollouts: bool = True) -> Path:
    """The benchmark library under ``out`` (built once: conversion is deterministic), through the
    application layer's pipeline: every file of ``motions`` converted with segmentation and the
    physical gate, the standing asset, and (with ``rollouts``) the RL-policy rollouts and the
    generative model's samples, gated too."""
    from skillmotion.pipeline import add_generated, add_rollouts, add_standing, convert_into_library
    from skillmotion_io.library.store import holds_index

    lib = out / "library.skm-lib"
    if holds_index(lib):
        return lib
    out.mkdir(parents=True, exist_ok=True)
    # the physical gate (TWIST2 executes every asset and its exit) keeps untrackable clips out, as in the CHOREO paper
    if convert_into_library([motions], lib, segment=True, trackability="twist2")["failed"]:
        raise SystemExit(f"converting {motions} failed")
    if add_standing(lib).status == "quarantined":
        raise SystemExit("adding the standing asset failed")
    if rollouts and add_rollouts(lib, trackability="twist2")["failed"]:
        raise SystemExit("the RL-policy rollouts failed")
    if rollouts and add_generated(lib, trackability="twist2")["failed"]:
        raise SystemExit("sampling the generative source failed")
    return lib


def library_labels(lib: Path) -> tuple[list[str], int]:
    from skillmotion_io.library.store import Library

    with Library(lib) as library:
        ids = [i for i in library.ids() if library.entry(i).status in ("admitted", "repaired")]
        labels = sorted({library.entry(i).metadata["semantic"]["label"] for i in ids})
    return labels, len(ids)


def run_episodes(jobs: list[lh.EpisodeJob], records_path: Path, *, workers: int | None,
                 scheduler: str | None) -> list[dict]:
    """Run the jobs not yet recorded; append each record as it finishes; return all records."""
    from skillmotion_io.executor import batch_size_for, make_executor, map_batched

    done = {r["key"]: r for r in lh.load_records(records_path)}
    todo = [j for j in jobs if j.key not in done]
    records_path.parent.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc="episodes", unit="ep", file=sys.stderr,
               disable=not sys.stderr.isatty())
    with open(records_path, "a") as fh:
        def finished(record: dict) -> None:
            fh.write(json.dumps(provenance.stamp_record(record)) + "\n")
            fh.flush()
            done[record["key"]] = record
            bar.update(1)

        with make_executor(workers, scheduler) as executor:
            # a task is a lockstep batch of episodes (skillmotion_runner.batch); records still land one by one
            size = min(EPISODES_PER_TASK, batch_size_for(len(todo), executor, workers))
            map_batched(lh.run_jobs, todo, executor, size, on_done=finished)
    bar.close()
    wanted = {j.key for j in jobs}
    return [r for k, r in done.items() if k in wanted]


def _reuse_full_method_episodes(source: Path, target: Path, wanted: set[str]) -> None:
    """Full CHOREO in the ablation is the same episode as CHOREO in Table 1 (same task, composition,
    seed and tracker): copy those records instead of running them twice."""
    have = {r["key"] for r in lh.load_records(target)}
    reuse = [r for r in lh.load_records(source) if r["key"] in wanted and r["key"] not in have]
    if reuse:
        target.parent.mkdir(parents=True, exist_ok=True)
        with open(target, "a") as fh:
            for r in reuse:
                fh.write(json.dumps(r) + "\n")


def methods(args: Any) -> list[str]:
    """The rows of ``long-horizon``: ``--methods`` (the five methods and the routing and recovery arms), in
    the order given; default the five methods."""
    from skillmotion_io.core.errors import UsageError

    given = [m.strip() for m in (getattr(args, "methods", None) or "").split(",") if m.strip()]
    known = [*lh.METHODS, *lh.CHOREO_ROWS, *ARMS]
    unknown = [m for m in given if m not in known]
    if unknown:
        raise UsageError(f"--methods: unknown method {unknown[0]!r}; known: {', '.join(known)}", field="methods")
    return list(dict.fromkeys(given)) or list(lh.METHODS)


def long_horizon(args: Any, *, ablation: bool = False) -> dict:
    """Table 1 (methods) or Table 4 (ablation) on the committed manifest."""
    started = time.perf_counter()
    proto = protocol_mod.from_args(args)  # bad options fail before the library is built
    out = Path(args.out)
    lib = benchmark_library(args)
    labels, n_assets = library_labels(lib)
    manifest = Path(args.manifest)
    if not manifest.exists():
        task_mod.write_manifest(task_mod.generate(labels), manifest,
                                generated_from={"library_assets": n_assets, "labels": len(labels)})
    tasks = proto.select(task_mod.load_manifest(manifest), labels)
    missing = sorted({lab for t in tasks for lab in t["plan"]} - set(labels))
    if missing:
        raise SystemExit(f"the manifest asks for labels the library does not serve: {missing[:5]}")
    name = "ablation" if ablation else "long_horizon"
    fixed = getattr(args, "assets", "default") == "fixed"
    if fixed:
        from skillmotion_bench import fixed_assets

        tasks = fixed_assets.attach(tasks, str(lib), Path(getattr(args, "manifest_v2", None) or fixed_assets.MANIFEST_V2))
        name += "_fixed"
    name += proto.suffix
    variants = list(lh.VARIANTS) if ablation else methods(args)
    jobs = [lh.EpisodeJob(task_id=t["id"], plan=tuple(t["plan"]), method="choreo" if ablation or v in ARMS or v in lh.CHOREO_ROWS else v,
                          variant=v,
                          library=str(lib), tracker=tr, seed=sd, perturb=proto.perturb,
                          joint_noise_rad=proto.joint_noise_rad,
                          rrd_dir=str(out / name / "failures"), assets=tuple(t["assets"]) if fixed else None)
            for tr in proto.trackers for sd in proto.seeds for v in variants for t in tasks]
    records_path = out / name / "records.jsonl"
    if ablation and not fixed:
        _reuse_full_method_episodes(out / "long_horizon" / "records.jsonl", records_path, {j.key for j in jobs})
    records = run_episodes(jobs, records_path, workers=args.workers, scheduler=args.scheduler)
    problems = lh.check_records(records, variants, tasks, trackers=list(proto.trackers), seeds=list(proto.seeds))
    summary = lh.summarise([r for r in records if r["tracker"] == proto.trackers[0]], variants)
    if len(proto.trackers) > 1:  # each further tracker's table on the same tasks
        summary["trackers"] = {tr: lh.summarise([r for r in records if r["tracker"] == tr], variants)
                               for tr in proto.trackers[1:]}
    lengths = sorted({len(t["plan"]) for t in tasks})
    wall = time.perf_counter() - started
    experiment = "ablation" if ablation else "long-horizon"  # the command's name, whatever the report's
    meta = {"command": " ".join(["skillmotion", "bench", experiment, *sys.argv[3:]]),
            "commit": _git_commit(), "tracker": ",".join(proto.trackers), "seed": args.seed, "tasks": len(tasks),
            "boundaries": sum(len(t["plan"]) - 1 for t in tasks), "library_assets": n_assets, "wall_s": wall,
            "workers": args.workers or "all cores", "machine": f"{platform.machine()}, {platform.python_version()}",
            "episodes": len(records), "episodes_sim_s": sum(r.get("duration_s") or 0.0 for r in records),
            "record_problems": problems, **proto.meta(), **provenance.report_stamp(lib)}
    report_dir = Path(args.results)
    report_dir.mkdir(parents=True, exist_ok=True)
    title = ("Ablation (paper Table 4)" if ablation else "Long-horizon composition (paper Table 1)") \
        + (", fixed-asset protocol" if fixed else "")
    extra = None
    if ablation:
        from skillmotion_bench import bounds

        summary["broken_bounds"] = bounds.summarise(records)
        extra = ("references breaking a bound", bounds.cells(summary["broken_bounds"]))
    md = long_horizon_markdown(title, summary, meta, lengths, "ablation" if ablation else "long_horizon", extra)
    if "recovery" in variants:
        summary["recovery"] = recovery_rates(records)
        md += recovery_markdown(summary["recovery"])
    if "routing" in variants:
        summary["routing"] = routing_summary(records)
        md += routing_markdown(summary["routing"])
    md += v2_markdown(summary, lengths, meta)
    md += "\n" + provenance.environment_markdown(records)
    if problems:
        md += "\nRecord problems: " + "; ".join(problems[:10]) + "\n"
    if fixed:
        md += "\n" + fixed_assets.__doc__.split("\n\n")[1].replace("\n", " ") + "\n\n" \
            + fixed_assets.beside_default(summary, report_dir / f"{name.removesuffix('_fixed')}.json")
    pngs = plots(summary, lengths, report_dir, name)
    md += "\n" + "\n".join(f"![{p.stem}]({p.name})" for p in pngs) + "\n"
    failures = [r["rrd"] for r in records if r.get("rrd")]
    if failures:
        md += f"\nA Rerun recording of each of the {len(failures)} failed episodes is under `{out / name / 'failures'}`.\n"
    (report_dir / f"{name}.md").write_text(md)
    (report_dir / f"{name}.json").write_text(json.dumps({"meta": meta, "summary": summary}, indent=1) + "\n")
    return {"meta": meta, "summary": summary, "report": str(report_dir / f"{name}.md")}


# ---------------------------------------------------------------------------- Table 3 and Table 2
TRACKER_SUBSET = 30
TRACKER_HORIZON_S = 3.0
SUBSET_SEED = 20260726


def _subset(lib: Path, n: int, source_kind: str = "motion_library") -> list[str]:
    """A deterministic subset of admitted assets of one source kind (seeded sample, sorted ids)."""
    import random

    from skillmotion_io.library.store import Library

    with Library(lib) as library:
        ids = sorted(i for i in library.ids() if library.entry(i).status in ("admitted", "repaired")
                     and library.entry(i).metadata["semantic"]["provenance"]["source_kind"] == source_kind)
    rng = random.Random(SUBSET_SEED)
    return sorted(rng.sample(ids, min(n, len(ids))))


def _run_many(jobs: list[tuple[str, str, str, float | None, int]]) -> list[dict]:
    """(library, asset id, tracker, horizon, seed) -> a compact episode record, for each job; the
    episodes of each tracker run as one lockstep batch (``skillmotion_runner.batch``)."""
    from skillmotion_io.library.store import Library
    from skillmotion_runner.batch import EpisodeJob, run_episodes
    from skillmotion_runner.episode_config import EpisodeConfig
    from skillmotion_runner.jobs import tracker_for
    from skillmotion_runner.reference import Reference

    assets = []
    for lib, aid, _, horizon, _ in jobs:
        with Library(lib) as library:
            asset = library.get(aid)
        traj = asset.trajectory
        if horizon is not None and traj.duration_s > horizon:
            n = int(round(horizon * traj.fps)) + 1
            traj = traj.with_arrays(**{k: v[:n] for k, v in traj.arrays().items()})
        assets.append((asset, traj))
    out: list[dict] = [{} for _ in jobs]
    by_tracker: dict[str, list[int]] = {}
    for i, job in enumerate(jobs):
        by_tracker.setdefault(job[2], []).append(i)
    for tracker, idx in by_tracker.items():
        recs = run_episodes([EpisodeJob(Reference(assets[i][1], jobs[i][1]), EpisodeConfig(seed=jobs[i][4]))
                             for i in idx], tracker_for(tracker))
        for i, rec in zip(idx, recs):
            asset, (_, aid, _, _, seed) = assets[i][0], jobs[i]
            out[i] = {"asset": aid, "tracker": tracker, "source_kind": asset.semantic.provenance.source_kind,
                      "success": rec.success, "fall_time": rec.fall_time, "mean_joint_error": rec.mean_joint_error,
                      "asset_sha256": asset.trajectory.content_sha256(), "seed": seed}
    return out


def _batch(jobs: list, args: Any) -> list[dict]:
    from skillmotion_io.executor import batch_size_for, make_executor, map_batched

    bar = tqdm(total=len(jobs), desc="episodes", unit="ep", file=sys.stderr, disable=not sys.stderr.isatty())
    with make_executor(args.workers, args.scheduler) as executor:
        size = min(EPISODES_PER_TASK, batch_size_for(len(jobs), executor, args.workers))
        out = map_batched(_run_many, jobs, executor, size, on_done=lambda r: bar.update(1))
    bar.close()
    return out


def trackers(args: Any) -> dict:
    """Table 3: the same 30 admitted trajectories, at most 3 s each, through every tracker."""
    from skillmotion_bench.stats import rate
    from skillmotion_runner.trackers import TRACKERS

    started = time.perf_counter()
    lib = benchmark_library(args)
    ids = _subset(lib, getattr(args, "subset", TRACKER_SUBSET))
    names = list(TRACKERS)
    records = _batch([(str(lib), aid, t, TRACKER_HORIZON_S, args.seed) for t in names for aid in ids], args)
    rows: list[dict[str, Any]] = []
    for t in names:
        recs = [r for r in records if r["tracker"] == t]
        errs = [r["mean_joint_error"] for r in recs if r["mean_joint_error"] == r["mean_joint_error"]]
        rows.append({"tracker": t, "success": rate(sum(r["success"] for r in recs), len(recs)),
                     "mean_joint_error": sum(errs) / len(errs) if errs else None})
    wall = time.perf_counter() - started
    lines = ["# Multi-tracker compatibility (paper Table 3)", "",
             "Command: `skillmotion bench trackers`  ", f"Commit: `{_git_commit()}`  ",
             f"{len(ids)} admitted motion-library trajectories (seeded subset), each at most "
             f"{TRACKER_HORIZON_S:.0f} s, resampled to 50 Hz by each tracker's reference adapter; seed {args.seed}; "
             f"wall time {wall:.0f} s", "", paper.note("trackers"), "",
             "| tracker | success | mean joint error (rad) | paper (GMT) |", "|---|---|---|---|"]
    for r in rows:
        s = r["success"]
        lo, hi = s["ci95"]
        err = "-" if r["mean_joint_error"] is None else f"{r['mean_joint_error']:.3f}"
        lines.append(f"| {r['tracker']} | {s['k']}/{s['n']} = {100 * s['rate']:.0f} % [{100 * lo:.0f}, "
                     f"{100 * hi:.0f}] | {err} | {paper.tracker_cell(r['tracker'])} |")
    lines += ["", "The paper's trackers with no counterpart here: " + ", ".join(paper.trackers_not_run(names)) + ".",
              "", "`kinematic` sets the state from the reference (no dynamics): the ceiling, not a tracker. "
              "`holosoma-loco` follows only the root's velocity, so its joint error is not comparable.", ""]
    return _write("trackers", lines, {"rows": rows, "assets": ids, "records": records, "wall_s": wall}, args, lib)


def sources(args: Any) -> dict:
    """Table 2: per source kind, how many imported and were admitted, and how many executed."""
    from skillmotion_bench.stats import rate
    from skillmotion_io.library.store import Library

    started = time.perf_counter()
    lib = benchmark_library(args)
    with Library(lib) as library:
        entries = [library.entry(i) for i in library.ids()]
    kinds = ("motion_library", "rl_policy", "generative")
    rows: list[dict[str, Any]] = []
    subset = _subset(lib, getattr(args, "subset", TRACKER_SUBSET))
    tested = {k: (subset if k == "motion_library" else _subset(lib, 10**6, k)) for k in kinds}
    records = _batch([(str(lib), aid, args.tracker, None, args.seed) for k in kinds for aid in tested[k]], args)
    for k in kinds:
        mine = [e for e in entries if e.metadata["semantic"]["provenance"]["source_kind"] == k]
        ok = [e for e in mine if e.status in ("admitted", "repaired")]
        recs = [r for r in records if r["source_kind"] == k]
        rows.append({"source": k, "imported": len(mine), "admitted": rate(len(ok), len(mine)),
                     "executed": rate(sum(r["success"] for r in recs), len(recs))})
    wall = time.perf_counter() - started
    lines = ["# Source adaptation (paper Table 2)", "", "Command: `skillmotion bench sources`  ",
             f"Commit: `{_git_commit()}`  ", f"Tracker {args.tracker}, seed {args.seed}; executed: a seeded subset of "
             f"{len(subset)} motion-library assets plus every admitted RL-policy and generative asset, whole clips; "
             f"wall time {wall:.0f} s", "", paper.note("sources"), "",
             "| source | imported | admitted | executed successfully | paper (GMT) |",
             "|---|---|---|---|---|"]
    for r in rows:
        a, x = r["admitted"], r["executed"]
        fmt = (lambda q: "-" if q["rate"] is None else f"{q['k']}/{q['n']} = {100 * q['rate']:.0f} %")  # noqa: E731
        lines.append(f"| {r['source']} | {r['imported']} | {fmt(a)} | {fmt(x)} | {paper.source_cell(r['source'])} |")
    total = {q: rate(sum(r[q]["k"] for r in rows), sum(r[q]["n"] for r in rows)) for q in ("admitted", "executed")}
    lines.append(f"| total | {sum(r['imported'] for r in rows)} | {fmt(total['admitted'])} | "
                 f"{fmt(total['executed'])} | {paper.source_cell('total')} |")
    if not any(r["imported"] for r in rows if r["source"] == "generative"):
        lines += ["", "No generative assets in this library: add samples with `skillmotion generate` or build it with `skillmotion bench library`."]
    return _write("sources", lines, {"rows": rows, "records": records, "wall_s": wall}, args, lib)


def _write(name: str, lines: list[str], data: dict, args: Any, lib: Path | None = None) -> dict:
    report_dir = Path(args.results)
    report_dir.mkdir(parents=True, exist_ok=True)
    stamp = provenance.report_stamp(lib)
    (report_dir / f"{name}.md").write_text("\n".join(lines) + "\n\n"
                                          + provenance.environment_markdown(data.get("records") or []))
    (report_dir / f"{name}.json").write_text(json.dumps({"commit": _git_commit(), **stamp, **data}, indent=1,
                                                        default=str) + "\n")
    return {"report": str(report_dir / f"{name}.md"), **{k: v for k, v in data.items() if k != "records"}}
