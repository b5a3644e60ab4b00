"""``skillmotion library ls|show|stats|add|add-standing|rm|compact|reindex|check-tracking|upgrade``: what a library holds, and
its upkeep."""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import orjson

from skillmotion_io.cli import args as args_
from skillmotion_io.cli import library_add_cmd
from skillmotion_io.cli.common import EXIT_OK, no_input, print_json
from skillmotion_io.cli.info_cmd import asset_summary, print_asset
from skillmotion_io.cli.outputs import outside_library
from skillmotion_io.core.errors import LibraryError
from skillmotion_io.library.store import IndexEntry, Library, is_library


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("library", help="list, show, count, remove and compact the assets of a library, reindex its "
                                       "boundary profiles and add trackers' evidence",
                       description="Query a library store (*.skm-lib) by label, alias, status and attributes; "
                                   "remove assets and compact the store.")
    lsub = p.add_subparsers(dest="library_command", metavar="ACTION", required=True)
    ls = lsub.add_parser("ls", aliases=["list"], help="one line per asset (filters combine)")
    ls.add_argument("library", type=Path)
    ls.add_argument("--label", "--select", dest="label", metavar="LABEL",
                    help="label or alias (case-insensitive), found over the index columns")
    ls.add_argument("--status", choices=["pending", "admitted", "quarantined", "repaired"])
    ls.add_argument("--motion-type", choices=["locomotion", "stationary"])
    ls.add_argument("--dataset")
    ls.add_argument("--json", action="store_true")
    ls.set_defaults(func=existing_library(run_ls))
    show = lsub.add_parser("show", help="the summary of one asset")
    show.add_argument("library", type=Path)
    show.add_argument("id")
    show.add_argument("--json", action="store_true")
    show.set_defaults(func=existing_library(run_show))
    stats = lsub.add_parser("stats", aliases=["count"], help="counts by status, dataset, source kind and label, and how many "
                                          "duplicate source files were merged")
    stats.add_argument("library", type=Path)
    stats.add_argument("--json", action="store_true")
    stats.set_defaults(func=existing_library(run_stats))
    _register_add_standing(lsub)
    rm = lsub.add_parser(
        "rm", aliases=["remove"], help="remove assets by id (their rows stay until 'library compact')",
        description="Remove the assets ID... from LIB in one atomic commit: the index is replaced in one rename, "
                    "so a reader sees all of them or none of them, and each removal is recorded under the index's "
                    "'removed' (id, partition, rows, generation). If any ID is not in the library, nothing is "
                    "removed and the command fails with SKM602. The rows stay on disk until 'skillmotion library "
                    "compact LIB' frees them.",
        epilog="Exit codes: 0 removed, 1 an unknown id (SKM602) or an unreadable library (SKM601), 2 usage error.")
    rm.add_argument("library", type=Path)
    rm.add_argument("ids", nargs="+", metavar="ID")
    rm.add_argument("--json", action="store_true", help="print {library, removed, generation, dead_rows} as JSON")
    rm.set_defaults(func=existing_library(run_rm))
    compact = lsub.add_parser(
        "compact", help="rewrite partitions without the rows of removed or replaced assets",
        description="Free the rows that no asset refers to any more (removed with 'library rm', or replaced by a "
                    "rerun). Each partition with such rows is copied, live rows only, into a new array beside the "
                    "old one; once the new arrays are on disk the index is replaced in one rename, and only then "
                    "are the old arrays deleted (while a reader has the library open, they are kept for the next "
                    "compaction: that reader may still use them). A kill at any point leaves either the old "
                    "library or the compacted one, never a mix; the next compaction deletes what a killed one "
                    "left. It holds the library's writer lock (other writers wait). A library without dead rows "
                    "is left untouched.",
        epilog="Exit codes: 0 compacted (or nothing to do), 1 an unreadable library (SKM601), 2 usage error.")
    compact.add_argument("library", type=Path)
    compact.add_argument("--json", action="store_true",
                         help="print the figures as JSON: generation before and after, rows and bytes before and "
                              "after, partitions rewritten and dropped, arrays removed and kept, seconds")
    compact.set_defaults(func=existing_library(run_compact))
    reindex = lsub.add_parser(
        "reindex", help="store the boundary profiles the composer screens candidates with",
        description="Compute the boundary profile (the motion state at each entry candidate) of every asset that "
                    "has none, or whose profile is stale (the asset changed) or damaged, and store it in the "
                    "library's index arrays, so that composing ranks candidates without reading their frames. "
                    "Libraries written before profiles existed need this once; assets added since carry theirs. "
                    "Each partition with such assets gets a new profile array; once it is on disk the index is "
                    "replaced in one rename, so a kill at any point leaves the old library or the reindexed one. "
                    "It holds the library's writer lock. A library whose profiles are all usable is left untouched.",
        epilog="Exit codes: 0 reindexed (or nothing to do), 1 an unreadable library (SKM601), 2 usage error.")
    reindex.add_argument("library", type=Path)
    reindex.add_argument("--json", action="store_true",
                         help="print the figures as JSON: assets, profiles computed and kept, why they were computed "
                              "(missing, stale, damaged), partitions rewritten, generation before and after, seconds")
    reindex.set_defaults(func=existing_library(run_reindex))
    _register_check_tracking(lsub)
    library_add_cmd.register(lsub)


def _register_check_tracking(lsub: argparse._SubParsersAction) -> None:
    ct = lsub.add_parser(
        "check-tracking", help="add physical-trackability evidence for more trackers, without reconverting",
        description="Execute the assets already in LIB with each tracker of --trackers (the admission gate's "
                    "check: the clip, then leaving it into standing in MuJoCo) and append one piece of "
                    "physical_trackability evidence per tracker to each asset, so that 'compose --trackers' can "
                    "route skills by it. An asset that already carries evidence from a tracker is not checked "
                    "again by it, and the standing asset, assets never gated and assets that failed validation "
                    "are not checked. The gate's rule then decides each status again: quarantined only when "
                    "every tracker's evidence is a fail, so an asset one tracker failed is admitted once another "
                    "passes it. An exit feasibility already recorded is kept; one is recorded where none was. "
                    "Only the index changes (frames and boundary profiles stay): in place, one index commit under "
                    "the writer lock every 128 assets, so an interrupted run keeps what it committed and a rerun "
                    "carries on; with --out, a copy of LIB is built beside NEWLIB and renamed into place at the "
                    "end, and LIB is not written to. With --conditions PROFILE the evidence added is each "
                    "tracker's robustness under --draws seeded draws of PROFILE instead (perturbed_trackability, "
                    "SPEC.md 7.2), for the assets that have none for it, and no status or exit changes.",
        epilog="Exit codes: 0 checked (or nothing to check), 1 an unreadable library (SKM601), --out over a "
               "non-empty path (SKM601) or an --ids glob matching no asset (SKM602), 2 usage error (an unknown "
               "tracker, profile or --draws). About 1 s per asset, tracker and core; with --conditions, about "
               "that per draw.")
    ct.add_argument("library", type=Path, metavar="LIB")
    ct.add_argument("--trackers", required=True, metavar="TRACKER[,TRACKER...]",
                    help="the trackability checks to run, in order (e.g. holosoma-wbt-ppo,holosoma-loco; the "
                         "names --check-tracking takes); the first that records an exit feasibility gives it")
    ct.add_argument("--ids", metavar="GLOB", help="only assets whose id matches this glob (e.g. 'gmt/*')")
    ct.add_argument("--conditions", default="nominal", metavar="nominal|PROFILE",
                    help="a perturbation profile of the runner (e.g. sim2real): instead of the gate's check, execute "
                         "each asset under --draws seeded draws of it and append perturbed_trackability evidence "
                         "(how many draws each tracker got through the clip; SPEC.md 7.2), which 'compose "
                         "--conditions PROFILE' ranks assets by; statuses and exits stay as they are "
                         "(default nominal: the gate's check)")
    ct.add_argument("--draws", type=args_.COUNT, default=4, metavar="K",
                    help="with --conditions PROFILE: draws per asset and tracker (default 4)")
    ct.add_argument("--out", type=outside_library, metavar="NEWLIB",
                    help="write the result as a new library here (a missing path or an empty directory) and "
                         "leave LIB as it is")
    ct.add_argument("--workers", type=args_.WORKERS, default=None, help="worker processes (default: CPU count)")
    ct.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask distributed scheduler")
    ct.add_argument("--json", action="store_true",
                    help="print the figures as one JSON document: per tracker assets checked, passed, warned, "
                         "failed and skipped; assets not checked by why; assets whose status changed; the "
                         "conditions and draws; generation before and after; seconds")
    ct.set_defaults(func=existing_library(run_check_tracking))


def _row(e: IndexEntry) -> dict[str, Any]:
    """One listing row, from the index columns alone (no metadata document is read)."""
    r = e.row
    return {"id": e.id, "label": e.label, "aliases": list(e.aliases), "status": e.status, "frames": e.length,
            "duration_s": round(float(r["duration_s"] or 0.0), 3), "motion_type": r["motion_type"],
            "dataset": r["dataset"], "source_kind": r["source_kind"],
            "reasons": orjson.loads(r["execution"] or "{}").get("admission", {}).get("reasons", [])}



def _register_add_standing(lsub: argparse._SubParsersAction) -> None:
    stand = lsub.add_parser(
        "add-standing", help="add the standing asset the composer uses for bridges",
        description="Build a standing pose held for a few seconds from the embodiment profile's home pose, level "
                    "it onto the floor with forward kinematics, admit it like any asset (label 'stand') and add it "
                    "to the library. The composer inserts it between skills too different to seam directly.")
    stand.add_argument("library", type=Path)
    stand.add_argument("--profile", default="unitree_g1_29dof")
    stand.add_argument("--seconds", type=args_.SECONDS, default=3.0, help="how long the pose is held (default 3)")
    stand.add_argument("--force", action="store_true", help="replace a standing asset the library already holds")
    stand.add_argument("--json", action="store_true")
    stand.set_defaults(func=run_add_standing)


def existing_library(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """``run`` for a LIB that must exist: a missing one is a missing input (SKM001, exit 2), as in every
    command; one that exists but holds no index stays SKM601."""
    def checked(args: argparse.Namespace) -> int:
        if not Path(args.library).exists():
            raise no_input(args.library, "no such library")
        return run(args)
    return checked

def run_ls(args: argparse.Namespace) -> int:
    with Library(args.library) as lib:
        def keep(e: IndexEntry) -> bool:
            return (args.motion_type is None or e.row["motion_type"] == args.motion_type) and \
                (args.dataset is None or e.row["dataset"] == args.dataset)

        rows = [_row(e) for e in lib.query(label=args.label, status=args.status, predicate=keep)]
    if args.json:
        print_json(rows)
        return EXIT_OK
    width = max([len(r["id"]) for r in rows] + [2])
    print(f"{'id':<{width}}  {'label':<24} {'status':<11} {'frames':>6} {'seconds':>8}  dataset")
    for r in rows:
        print(f"{r['id']:<{width}}  {r['label'][:24]:<24} {r['status']:<11} {r['frames']:>6} "
              f"{r['duration_s']:>8.2f}  {r['dataset'] or '-'}")
    print(f"{len(rows)} assets")
    return EXIT_OK


def run_show(args: argparse.Namespace) -> int:
    with Library(args.library) as lib:
        asset = lib.get(args.id)
        summary = asset_summary(asset, f"{args.library}#{args.id}")
        summary["reasons"] = list(asset.execution.admission.reasons)
        summary["evidence"] = [e.to_dict() for e in asset.execution.admission.evidence]
    if args.json:
        print_json(summary)
    else:
        print_asset(summary)
        for reason in summary["reasons"]:
            print(f"  reason     {reason}")
        for ev in summary["evidence"]:
            print(f"  evidence   {ev['check']}: {ev['result']}{evidence_detail(ev)} {' '.join(ev.get('codes', []))}")
    return EXIT_OK


def evidence_detail(ev: dict) -> str:
    """What an execution-evidence entry measured, in a few words: the tracker, and under a perturbation
    profile how many draws it got through (SPEC.md 7.1, 7.2)."""
    m = ev.get("measured") or {}
    if ev.get("check") == "perturbed_trackability" and "tracker" in m:
        return f" ({m['tracker']}, {m.get('survived')}/{m.get('draws')} draws of {m.get('conditions')} got through)"
    if ev.get("check") == "physical_trackability" and "tracker" in m:
        err = m.get("mean_joint_error")
        return f" ({m['tracker']}{f', mean joint error {err:.3f} rad' if isinstance(err, (int, float)) else ''})"
    return ""


def run_stats(args: argparse.Namespace) -> int:
    from skillmotion_io.ingest.fingerprint import duplicates_merged
    from skillmotion_io.library.compact import dead_rows

    with Library(args.library) as lib:
        rows = [_row(e) for e in lib.entries.values()]
        dead, removed = sum(dead_rows(lib).values()), len(lib.removed)
        merged = duplicates_merged(lib.entries)
    duration_s = round(sum(r["duration_s"] for r in rows), 2)
    counts: dict[str, dict[str, int]] = {
        "status": dict(Counter(r["status"] for r in rows)),
        "datasets": dict(Counter(r["dataset"] for r in rows).most_common()),
        "source_kinds": dict(Counter(r["source_kind"] for r in rows)),
        "motion_types": dict(Counter(r["motion_type"] for r in rows)),
        "labels": dict(Counter(r["label"] for r in rows).most_common()),
    }
    stats: dict[str, object] = {
        "id": str(args.library), "assets": len(rows), "frames": sum(r["frames"] for r in rows),
        "dead_rows": dead, "removed_since_compaction": removed, "duplicates_merged": merged,
        "duration_s": duration_s, **counts,
    }
    if args.json:
        print_json(stats)
        return EXIT_OK
    print(f"{args.library}: {len(rows)} assets, {stats['frames']} frames, {duration_s / 60:.1f} min"
          + (f"; {dead} rows of removed or replaced assets ('skillmotion library compact' frees them)" if dead else "")
          + (f"; {merged} duplicate source files merged into the assets they repeat (provenance.also_from)"
             if merged else ""))
    for key in ("status", "datasets", "source_kinds", "motion_types"):
        print(f"  {key:<13} " + ", ".join(f"{k} {v}" for k, v in counts[key].items()))
    print(f"  {'labels':<13} " + ", ".join(f"{k} {v}" for k, v in list(counts["labels"].items())[:15]))
    return EXIT_OK


def run_add_standing(args: argparse.Namespace) -> int:
    from skillmotion_io.cli.outputs import CODE_OUTPUT_EXISTS
    from skillmotion_io.core.errors import UsageError
    from skillmotion_io.ingest.admission import admit
    from skillmotion_io.motion.standing import STANDING_ID, make_standing_asset

    if is_library(args.library) and not args.force:
        with Library(args.library) as held:
            if STANDING_ID in held.ids():
                raise UsageError(f"already holds {STANDING_ID}; pass --force to replace it", code=CODE_OUTPUT_EXISTS,
                                 path=args.library, field="force")
    asset = admit(make_standing_asset(args.profile, seconds=args.seconds), motion=True)
    with Library(args.library, mode="a") as lib:
        lib.add(asset, replace=True)
    if args.json:
        print_json({"id": asset.id, "status": asset.status, "frames": asset.trajectory.num_frames})
    else:
        print(f"{asset.id}: {asset.status}, {asset.trajectory.duration_s:.1f} s of standing at "
              f"{float(asset.trajectory.root_pos[0, 2]):.3f} m")
    return EXIT_OK if asset.status != "quarantined" else 1


def run_rm(args: argparse.Namespace) -> int:
    from skillmotion_io.library.compact import dead_rows

    if not is_library(args.library):
        raise LibraryError("not a SkillMotion library (no index)", path=args.library, code="SKM601")
    removed = list(dict.fromkeys(args.ids))
    with Library(args.library, mode="a") as lib:
        lib.remove(removed, missing_ok=False)
        doc = {"library": str(args.library), "removed": removed, "generation": lib.generation,
               "assets": len(lib), "dead_rows": sum(dead_rows(lib).values())}
    if args.json:
        print_json(doc)
    else:
        print(f"removed {len(removed)} assets from {doc['library']} (generation {doc['generation']}); "
              f"{doc['assets']} remain; {doc['dead_rows']} rows await 'skillmotion library compact'")
    return EXIT_OK


def run_compact(args: argparse.Namespace) -> int:
    from skillmotion_io.library.compact import compact_library

    doc = compact_library(args.library).to_dict()
    if args.json:
        print_json(doc)
    elif doc["generation"] == doc["generation_before"]:
        print(f"{doc['library']}: nothing to compact ({doc['rows_after']} rows, all live)"
              + (f"; removed {len(doc['arrays_removed'])} stray arrays" if doc["arrays_removed"] else ""))
    else:
        print(f"compacted {doc['library']} in {doc['seconds']:.2f} s: {doc['rows_before']} -> {doc['rows_after']} "
              f"rows, {doc['bytes_before'] / 1e6:.1f} -> {doc['bytes_after'] / 1e6:.1f} MB; "
              f"{len(doc['partitions_rewritten'])} partitions rewritten, {len(doc['partitions_dropped'])} dropped "
              f"(generation {doc['generation']})")
    if doc["arrays_kept"] and not args.json:
        print(f"  kept {len(doc['arrays_kept'])} superseded arrays: a reader has the library open; the next "
              "compaction deletes them")
    return EXIT_OK


def run_reindex(args: argparse.Namespace) -> int:
    from skillmotion_io.cli.common import progress
    from skillmotion_io.library.reindex import reindex_library

    bars: list[Any] = []

    def advance(done: int, total: int) -> None:
        if not bars:
            bars.append(progress(total, "profiling"))
        bars[0].update(1)

    try:
        doc = reindex_library(args.library, on_asset=advance).to_dict()
    finally:
        for bar in bars:
            bar.close()
    if args.json:
        print_json(doc)
    elif doc["generation"] == doc["generation_before"]:
        print(f"{doc['library']}: nothing to reindex (all {doc['assets']} assets have usable boundary profiles)")
    else:
        why = ", ".join(f"{doc[k]} {k}" for k in ("missing", "stale", "damaged") if doc[k])
        print(f"reindexed {doc['library']} in {doc['seconds']:.2f} s: {doc['profiled']} boundary profiles computed "
              f"({why}), {doc['kept']} kept; {len(doc['partitions_rewritten'])} partitions rewritten "
              f"(generation {doc['generation']})")
    return EXIT_OK


def run_check_tracking(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from skillmotion_io.cli.common import interactive
    from skillmotion_io.core.errors import UsageError
    from skillmotion_io.library.check_tracking import check_library_tracking

    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: give at least 1")
    bar = tqdm(total=0, desc="checking", unit="asset", file=sys.stderr, disable=not interactive())

    def start(total: int) -> None:
        bar.reset(total=total)

    try:
        doc = check_library_tracking(args.library, args.trackers, ids=args.ids, out=args.out, workers=args.workers,
                                     scheduler=args.scheduler, conditions=args.conditions, draws=args.draws,
                                     on_start=start,
                                     on_done=lambda _: bar.update(1)).to_dict()
    finally:
        bar.close()
    if args.json:
        print_json(doc)
        return EXIT_OK
    where = f" into {doc['out']}" if doc["out"] else ""
    under = f" under {doc['draws']} draws of {doc['conditions']}" if doc["conditions"] != "nominal" else ""
    print(f"checked {doc['library']}{where}{under} in {doc['seconds']:.1f} s: {doc['assets']} assets")
    for name, c in doc["counts"].items():
        print(f"  {name:<18} {c['checked']} checked: {c['passed']} passed, {c['warned']} warned, {c['failed']} "
              f"failed; {c['skipped']} skipped")
    skipped = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in doc["not_checked"].items() if v)
    if skipped:
        print(f"  not checked: {skipped}")
    for ch in doc["changed"]:
        print(f"  {ch['id']}: {ch['before']} -> {ch['after']}")
    return EXIT_OK
