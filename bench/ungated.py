"""Composition on a library with no physical gate: the setting a new user starts in.

A user converts their clips with ``--segment`` and no ``--check-tracking`` (so no
asset carries execution evidence), adds the standing asset, and composes seeded
five-action plans. Every method must compose every plan (a refusal is a failure);
CHOREO and direct switching are then executed with the tracker and compared on the
same tasks (paired sign test), and so is CHOREO verifying unproven or close
candidates by simulation (``choreo+verify``). The other methods are composed only,
which is cheap and shows that none refuses a plan.

``--perturb PROFILE --seeds K`` runs the executed rows under the runner's perturbation profile over K
trial seeds, as ``bench long-horizon`` does (CHOREO declaring the profile, every method of a plan meeting
the same draws), and ``--methods`` keeps some of the executed rows; the report is then
``ungated_PROFILE_xK.md``.
"""

from __future__ import annotations

import json
import sys
import time
from argparse import Namespace
from pathlib import Path
from typing import Any

from skillmotion_bench import long_horizon as lh
from skillmotion_bench import tasks as task_mod

SEED = 20261215
TASKS = 200
LENGTH = 5
EXECUTED = ("direct", "choreo", lh.VERIFIED)


def build_library(out: Path, motions: Path, workers: int | None, scheduler: str | None) -> Path:
    """``skillmotion convert MOTIONS --segment`` and ``library add-standing``, through the Python API."""
    from functools import partial

    from skillmotion_io.executor import make_executor, map_unordered
    from skillmotion_io.ingest.admission import admit
    from skillmotion_io.ingest.convert_job import convert_file, expand_sources
    from skillmotion_io.library.store import Library, holds_index
    from skillmotion_io.motion.standing import make_standing_asset

    lib = out / "ungated.skm-lib"
    if holds_index(lib):
        return lib
    files, _ = expand_sources([str(motions)])
    with make_executor(workers, scheduler) as ex:
        results = map_unordered(partial(convert_file, segment_range=(3.0, 8.0)), files, ex)
    with Library(lib, mode="a") as store:
        for r in sorted(results, key=lambda r: r.path):
            if r.assets:
                store.add_many(r.assets)
        store.add(admit(make_standing_asset(), motion=True), replace=True)
    return lib


def executed_rows(args: Any) -> tuple[str, ...]:
    """The rows executed: ``--methods`` where given (each one of ``EXECUTED``), else all of them."""
    from skillmotion_io.core.errors import UsageError

    given = tuple(m.strip() for m in (getattr(args, "methods", None) or "").split(",") if m.strip())
    unknown = [m for m in given if m not in EXECUTED]
    if unknown:
        raise UsageError(f"--methods: bench ungated executes {', '.join(EXECUTED)}, not {unknown[0]!r}",
                         field="methods")
    return given or EXECUTED


def compose_only(tasks: list[dict], lib: Path, methods: tuple[str, ...], tracker: str = "twist2",
                 conditions: str = "nominal") -> dict[str, dict]:
    """Per method: how many plans composed, the first refusals' reasons, the composition time per
    boundary, and for ``choreo+verify`` what its simulation checks cost (composed for ``conditions``)."""

    from skillmotion_composer.api import compose_labels

    source = lh._source(str(lib))
    out = {}
    for m in methods:
        failures, seconds, checks = [], 0.0, []
        config, verifier = lh.bench_composer(m, tracker, conditions)
        for t in tasks:
            started = time.perf_counter()
            try:
                c = compose_labels(list(t["plan"]), source, method=m.split("+")[0], config=config, verifier=verifier)
                composition = c.asset.semantic.provenance.composition
                assert composition is not None  # a composed asset records its composition
                checks += [b.verification for b in composition.boundaries]
            except Exception as exc:  # a refusal is the measured failure
                failures.append(f"{t['id']}: {type(exc).__name__}: {exc}")
            seconds += time.perf_counter() - started
        n_b = sum(len(t["plan"]) - 1 for t in tasks)
        out[m] = {"composed": len(tasks) - len(failures), "tasks": len(tasks), "failures": failures[:5],
                  "ms_per_boundary": 1e3 * seconds / max(n_b, 1)}
        if verifier is not None:
            done = [v for v in checks if v]
            out[m]["verified_boundaries"] = len(done)
            out[m]["boundaries"] = n_b
            out[m]["candidates_run"] = sum(v["tried"] for v in done)
            out[m]["none_survived"] = sum(v["chosen"] < 0 for v in done)
            out[m]["verify_s_per_verified_boundary"] = (sum(v["wall_s"] for v in done) / len(done)) if done else 0.0
    return out


def run(args: Any) -> dict:
    from skillmotion_bench import protocol, provenance
    from skillmotion_bench.driver import RESULTS, _git_commit, library_labels, run_episodes
    from skillmotion_bench.report import long_horizon_markdown, v2_markdown

    started = time.perf_counter()
    proto = protocol.from_args(Namespace(**{**vars(args), "budget": None}))  # seeds and profile; no budget here
    executed = executed_rows(args)
    out = Path(args.out)
    lib = Path(args.library) if getattr(args, "library", None) else build_library(
        out, Path(args.motions), args.workers, args.scheduler)
    labels, n_assets = library_labels(lib)
    n = args.limit or TASKS
    tasks = task_mod.generate(labels, seed=SEED, counts={LENGTH: n}, prefix="ug")
    composed = compose_only(tasks, lib, (*lh.METHODS, lh.VERIFIED), args.tracker, proto.perturb)
    jobs = [lh.EpisodeJob(task_id=t["id"], plan=tuple(t["plan"]), method=m.split("+")[0], variant=m, library=str(lib),
                          tracker=args.tracker, seed=seed, rrd_dir=None, perturb=proto.perturb,
                          joint_noise_rad=proto.joint_noise_rad)
            for seed in proto.seeds for m in executed for t in tasks]
    name = "ungated" + "".join(f"_{p}" for p in ([proto.perturb] if proto.perturb != "nominal" else [])
                               + ([f"x{len(proto.seeds)}"] if len(proto.seeds) > 1 else []))
    records = run_episodes(jobs, out / name / "records.jsonl", workers=args.workers, scheduler=args.scheduler)
    summary = lh.summarise(records, list(executed))
    meta = {"command": " ".join(["skillmotion", "bench", "ungated", *sys.argv[3:]]), "commit": _git_commit(),
            "tracker": args.tracker, "seed": args.seed, "tasks": len(tasks), "boundaries": len(tasks) * (LENGTH - 1),
            "library_assets": n_assets, "wall_s": time.perf_counter() - started,
            "workers": args.workers or "all cores", "machine": sys.platform,
            "episodes": len(records), "episodes_sim_s": sum(r.get("duration_s") or 0.0 for r in records),
            "perturb": proto.perturb, "seeds": list(proto.seeds), "joint_noise_rad": proto.joint_noise_rad,
            "record_problems": lh.check_records(records, list(executed), tasks, trackers=[args.tracker],
                                                seeds=list(proto.seeds)), **provenance.report_stamp(lib)}
    md = long_horizon_markdown(f"Composition without the physical gate ({n} seeded {LENGTH}-action plans)",
                               summary, meta, [LENGTH], None)
    if proto.perturb != "nominal" or len(proto.seeds) > 1:
        md += v2_markdown(summary, [LENGTH], meta)
    md += ("\nThe library: every file of the motion folder converted with `--segment` (3-8 s pieces) and no "
           "physical check, so no asset carries execution evidence, plus the standing asset. Plans drawn with "
           f"seed {SEED} from its labels.\n\nComposition alone, every method (a refusal counts as a failure):\n\n"
           "| method | composed | ms per boundary | first refusals |\n|---|---|---|---|\n")
    for m, c in composed.items():
        md += (f"| {m} | {c['composed']}/{c['tasks']} | {c['ms_per_boundary']:.0f} | "
               f"{'; '.join(c['failures'][:2]) or '-'} |\n")
    v = composed.get(lh.VERIFIED)
    if v:
        md += (f"\n`{lh.VERIFIED}` verified {v['verified_boundaries']} of {v['boundaries']} boundaries by simulation "
               f"(up to {lh.VERIFY_CANDIDATES} candidates each; {v['candidates_run']} candidate runs, "
               f"{v['verify_s_per_verified_boundary']:.2f} s per verified boundary; at {v['none_survived']} "
               "boundaries no candidate survived and the ranking stood).\n")
    md += "\n" + provenance.environment_markdown(records)
    report_dir = Path(getattr(args, "results", RESULTS))
    report_dir.mkdir(parents=True, exist_ok=True)
    (report_dir / f"{name}.md").write_text(md)
    (report_dir / f"{name}.json").write_text(json.dumps({"meta": meta, "summary": summary, "composed": composed},
                                                        indent=1) + "\n")
    return {"meta": meta, "summary": summary, "composed": composed, "report": str(report_dir / f"{name}.md")}
