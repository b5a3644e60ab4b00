"""CHOREO's bridged episodes again, with the composer's transition settings changed.

    python bench/studies/bridge_trial.py --records bench/out/long_horizon_fixed_sim2real_x3/records.jsonl \
        --settings '{"delta": 1e9}' --workers 2

From a ``bench long-horizon`` records file it takes the CHOREO episodes in which a boundary was bridged
(reached and decided ``bridge``; with ``--all``, every CHOREO episode) and composes each again exactly as the benchmark did (same task, fixed
assets if any, trial seed, perturbation draw and initial noise), with ``--settings`` changing the
composer's ``delta`` (d at or above it bridges; a huge value seams everywhere), the bridge's
``stand_s`` or the seam ``stretch`` factors. Each is run through the stepping core as the benchmark
runs it. Printed: how many of those episodes complete as recorded, with the settings, and with direct
switching (from the same records file). With no settings the rerun reproduces the records.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

from tqdm import tqdm

from skillmotion_io.executor import make_executor, map_unordered

SETTINGS = ("delta", "stand_s", "stretch")


def bridged(records: Path, every: bool = False) -> tuple[list[dict[str, Any]], dict[tuple[str, int], bool]]:
    """The CHOREO records with a reached bridge (``every``: all of them), and direct switching's success per
    (task, seed)."""
    rows = [json.loads(line) for line in records.read_text().splitlines() if line.strip()]
    picked = [r for r in rows if r.get("variant") == "choreo" and not r.get("error")
              and (every or any(b.get("decision") == "bridge" and b.get("reached") for b in r["boundaries"]))]
    direct = {(r["task_id"], r["seed"]): bool(r["success"]) for r in rows if r.get("variant") == "direct"}
    return picked, direct


def configured(config: Any, settings: dict[str, Any]) -> Any:
    """``config`` with ``settings`` (``SETTINGS``) applied; ValueError naming an unknown field."""
    unknown = sorted(set(settings) - set(SETTINGS))
    if unknown:
        raise ValueError(f"bridge trial settings: unknown field {unknown[0]!r} (known: {', '.join(SETTINGS)})")
    if "delta" in settings:
        config = replace(config, delta=float(settings["delta"]))
    if "stand_s" in settings:
        config = replace(config, bridge=replace(config.bridge, stand_s=float(settings["stand_s"])))
    if "stretch" in settings:
        config = replace(config, search=replace(config.search, stretch=tuple(float(x) for x in settings["stretch"])))
    return config


def trial(job: tuple[dict[str, Any], str, dict[str, Any]]) -> dict[str, Any]:
    """One record's episode again under ``settings``: its success (an executor's job)."""
    record, library, settings = job
    from skillmotion_bench import long_horizon as lh

    episode = lh.EpisodeJob(task_id=record["task_id"], plan=tuple(record["plan"]), method="choreo",
                            variant="choreo", library=library, seed=record["seed"],
                            assets=tuple(record["fixed_assets"]) if record.get("fixed_assets") else None,
                            perturb=record.get("perturb", "nominal"), joint_noise_rad=record.get("joint_noise_rad", 0.0))
    out = lh.run_job(episode, configure=partial(configured, settings=settings))
    return {"task_id": record["task_id"], "seed": record["seed"], "recorded": bool(record["success"]),
            "success": bool(out["success"])}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python bench/studies/bridge_trial.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--records", type=Path, required=True, help="a bench long-horizon records.jsonl")
    ap.add_argument("--library", default="bench/out/library.skm-lib", help="the library the run composed from")
    ap.add_argument("--settings", type=json.loads, default={}, metavar="JSON",
                    help="composer settings to change: delta, stand_s, stretch (e.g. '{\"delta\": 1e9}')")
    ap.add_argument("--all", action="store_true", help="every CHOREO episode of the records, not only those that bridged")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: the shared executor's, one per core)")
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    args = ap.parse_args(argv)
    if not args.records.is_file():
        ap.error(f"--records {args.records}: no such file")
    if not isinstance(args.settings, dict):
        ap.error("--settings: a JSON object, e.g. '{\"delta\": 1e9}'")
    try:
        from skillmotion_bench.long_horizon import bench_composer

        configured(bench_composer("choreo", "twist2")[0], args.settings)
    except (ValueError, TypeError) as exc:
        ap.error(str(exc))
    picked, direct = bridged(args.records, every=args.all)
    jobs = [(r, args.library, args.settings) for r in picked]
    with tqdm(total=len(jobs), desc="bridged episodes", unit="episode", file=sys.stderr, disable=args.json) as bar, \
            make_executor(args.workers) as executor:
        results = map_unordered(trial, jobs, executor, on_done=lambda _: bar.update())
    doc = {"records": str(args.records), "settings": args.settings, "episodes": len(results),
           "recorded_completed": sum(r["recorded"] for r in results),
           "completed": sum(r["success"] for r in results),
           "direct_completed": sum(direct.get((r["task_id"], r["seed"]), False) for r in results),
           "trials": results}
    if args.json:
        print(json.dumps(doc))
        return 0
    print(f"{doc['episodes']} CHOREO episodes{'' if args.all else ' with a bridge'}: completed {doc['recorded_completed']} as recorded, "
          f"{doc['completed']} with {json.dumps(args.settings)}, {doc['direct_completed']} by direct switching")
    return 0


if __name__ == "__main__":
    sys.exit(main())
