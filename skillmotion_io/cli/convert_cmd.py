"""``skillmotion convert``: source datasets into an admitted SkillMotion library."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from skillmotion_io.cli.common import EXIT_INVALID, EXIT_OK, EXIT_USAGE, error, interactive, print_json
from skillmotion_io.convert_job import expand_sources
from skillmotion_io.convert_library import convert_sources
from skillmotion_io.converters import available_converters


def register(sub: argparse._SubParsersAction) -> None:
    formats = ", ".join(sorted(available_converters()))
    p = sub.add_parser(
        "convert", help="convert motion datasets into a SkillMotion library",
        description="Convert source clips (files, directories, globs) into canonical 30 Hz SkillMotion assets "
                    "in LIBRARY. Formats are detected by content; --format overrides. Each asset goes through "
                    "the admission gate: admitted, or quarantined with its reasons (kept, never used for "
                    "composition). Inside directories, files whose name and leading bytes claim no format "
                    "(README, LICENSE) are skipped and listed; a file whose extension (.csv, .npz, .pkl) or "
                    "leading bytes (a zip of .npy arrays, a binary pickle) claim a format but which does not "
                    "parse is a damaged file: it is listed as failed with the parser's reason and its code. "
                    f"Formats: {formats}.",
        epilog="Exit codes: 0 every file of a known format converted (quarantined assets count as converted; "
               "skipped files do not count), 1 any file failed (a damaged file found in a directory, a file "
               "named on the command line that could not be read, a missing path), even when the others "
               "converted: they are committed to the library all the same, 2 usage error. The report (--json, "
               "and LIBRARY/convert_report.json) lists each failed file with its path, code and error. "
               "Rerunning skips files already converted and retries the failed ones.")
    p.add_argument("sources", nargs="+", metavar="SRC")
    p.add_argument("-o", "--output", "--library", dest="library", type=Path, required=True, metavar="LIBRARY")
    p.add_argument("--format", choices=sorted(available_converters()), help="skip detection: read every file so")
    p.add_argument("--fps", type=float, help="source frame rate, for formats that do not store one")
    p.add_argument("--no-levelling", dest="levelling", action="store_false",
                   help="keep the source's root height and leave contacts unknown (no robot model needed); "
                        "by default clips are levelled onto the floor, contacts inferred and motion checked "
                        "with forward kinematics of the G1 model")
    p.add_argument("--check-tracking", nargs="?", const="twist2", default=None, metavar="TRACKER[,TRACKER...]",
                   help="admission also executes every asset in MuJoCo with each TRACKER (default twist2; e.g. "
                        "twist2,holosoma-loco) and then leaves it into standing, recording evidence per tracker; "
                        "clips no tracker can follow are quarantined and the first tracker's exit feasibility is "
                        "recorded in the exit boundary (about 1 s per asset, tracker and core)")
    p.add_argument("--aliases", type=Path, metavar="FILE",
                   help="a JSON alias file: {\"labels\": {\"FILE-GLOB\": \"label\"}, \"aliases\": {\"label\": "
                        "[\"alias\", ...]}} applied on top of the labels guessed from file names")
    p.add_argument("--segment", action="store_true",
                   help="split long clips at low-velocity frames into skill-sized assets")
    p.add_argument("--min-seconds", type=float, default=3.0, help="shortest segment with --segment (default 3)")
    p.add_argument("--max-seconds", type=float, default=8.0, help="longest segment with --segment (default 8)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: CPU count)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask distributed scheduler")
    p.add_argument("--keep-duplicates", action="store_true",
                   help="keep every file as its own asset; by default a file whose normalised trajectory is "
                        "one already converted (the same clip in another format) is recorded in that asset's "
                        "provenance.also_from instead")
    p.add_argument("--report", type=Path, help="write the JSON report here (default: LIBRARY/convert_report.json)")
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.fps is not None and args.fps <= 0:
        error(f"--fps {args.fps}: a frame rate must be positive")
        return EXIT_USAGE
    if args.segment and not 0 < args.min_seconds < args.max_seconds:
        error("--min-seconds must be positive and below --max-seconds")
        return EXIT_USAGE
    sources, missing = expand_sources(args.sources)
    for m in missing:
        error(f"{m}: no such file or directory")
    from tqdm import tqdm

    bar = tqdm(total=0, desc="converting", unit="file", file=sys.stderr, disable=not interactive())
    try:
        report = convert_sources(
            sources, args.library, missing=missing, format_id=args.format, fps=args.fps,
            segment_range=(args.min_seconds, args.max_seconds) if args.segment else None,
            levelling=args.levelling, trackability=args.check_tracking,
            alias_file=str(args.aliases) if args.aliases else None, keep_duplicates=args.keep_duplicates,
            workers=args.workers, scheduler=args.scheduler, report_path=args.report,
            on_start=lambda total: bar.reset(total=total), on_done=lambda _: bar.update(1))
    finally:
        bar.close()
    if args.json:
        print_json(report)
    else:
        _print_summary(report)
    return EXIT_INVALID if report["failed"] else EXIT_OK


def _print_summary(report: dict[str, Any]) -> None:
    print(f"converted {report['files']} files into {report['library']} in {report['seconds']:.1f} s: "
          f"{report['assets']} assets ({report['admitted']} admitted, {report['repaired']} repaired, "
          f"{report['quarantined']} quarantined), "
          f"{report['frames']} frames; {report['files_unchanged']} files already there"
          + (f"; {len(report['failed'])} failed" if report["failed"] else "")
          + (f"; {len(report['duplicates_merged'])} duplicates merged into the assets they repeat (provenance."
             "also_from)" if report.get("duplicates_merged") else ""))
    if report["formats"]:
        print("  formats: " + ", ".join(f"{k} {v}" for k, v in sorted(report["formats"].items())))
    for a in report["assets_detail"]:
        if a["status"] in ("quarantined", "repaired"):
            print(f"  {a['status']} {a['id']}: {'; '.join(a['reasons'])[:300]}")
    for f in report["failed"]:
        print(f"  failed {f['path']}: {f['error']}")
    if report["skipped"]:
        print(f"  skipped {len(report['skipped'])} files of no known format: "
              + ", ".join(Path(s["path"]).name for s in report["skipped"][:8])
              + (" ..." if len(report["skipped"]) > 8 else ""))
