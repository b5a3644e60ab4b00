"""``skillmotion convert``: source datasets into an admitted SkillMotion library."""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path
from typing import Any

from skillmotion_io.cli import args as args_
from skillmotion_io.cli.common import (
    CODE_NO_INPUT,
    EXIT_INVALID,
    EXIT_OK,
    error,
    interactive,
    no_input,
    print_json,
)
from skillmotion_io.cli.outputs import check_output
from skillmotion_io.converters import available_converters
from skillmotion_io.core.errors import ConversionError, UsageError
from skillmotion_io.ingest.convert_job import SourceFile, expand_sources
from skillmotion_io.ingest.convert_library import convert_sources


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
    p.add_argument("--fps", type=args_.RATE, help="source frame rate, for formats that do not store one")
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
    p.add_argument("--min-seconds", type=args_.SECONDS, default=3.0, help="shortest segment with --segment (default 3)")
    p.add_argument("--max-seconds", type=args_.SECONDS, default=8.0, help="longest segment with --segment (default 8)")
    p.add_argument("--workers", type=args_.WORKERS, default=None, help="worker processes (default: CPU count)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask distributed scheduler")
    p.add_argument("--keep-duplicates", action="store_true",
                   help="keep every file as its own asset; by default a file whose normalised trajectory is "
                        "one already converted (the same clip in another format) is recorded in that asset's "
                        "provenance.also_from instead")
    p.add_argument("--report", type=Path, help="write the JSON report here (default: LIBRARY/convert_report.json); "
                   "not inside a library folder; an existing file other than an earlier report needs --force")
    p.add_argument("--force", action="store_true", help="replace an existing --report file")
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.segment and not args.min_seconds < args.max_seconds:
        raise UsageError("--min-seconds must be below --max-seconds", field="--min-seconds")
    sources, missing = expand_sources(args.sources)
    sources = _distinct(sources)
    if not sources:  # nothing to read: no library is created
        raise no_input(", ".join(missing) if missing else ", ".join(args.sources),
                       "no such file or directory" if missing else "no source files found (an empty folder, "
                       "or a glob that matches nothing)")
    _check_outputs(args, sources)
    for m in missing:
        error(f"{m}: {CODE_NO_INPUT} no such file or directory")
    created = not args.library.exists()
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
    report["assets_merged"] = len(report.get("duplicates_merged") or [])
    report["files_missing"] = len(missing)
    if created and report["assets"] == 0 and not report["files_unchanged"]:
        shutil.rmtree(args.library, ignore_errors=True)  # no input was usable: leave no empty library behind
        report["library_created"] = False
    if args.json:
        print_json(report)
    else:
        _print_summary(report)
    if report["failed"]:
        return EXIT_INVALID
    if report["assets"] == 0 and not report["files_unchanged"]:
        error(f"{', '.join(args.sources)}: {ConversionError.code} nothing converted: no file of a known format "
              "(see the skipped files above)")
        return EXIT_INVALID
    return EXIT_OK


def _distinct(sources: list[SourceFile]) -> list[SourceFile]:
    """Each file once, however many times the arguments name it (a file and its folder, a glob and a name)."""
    seen: set[Path] = set()
    out = []
    for s in sources:
        key = s.path.resolve()
        if key not in seen:
            seen.add(key)
            out.append(s)
    return out


def _check_outputs(args: argparse.Namespace, sources: list[SourceFile]) -> None:
    """The library and the report may be written, before any work (the output policy, ``cli.outputs``)."""
    inputs = [Path(spec) for spec in args.sources if Path(spec).exists()] + [s.path for s in sources]
    check_output(args.library, kind="library", option="-o", inputs=inputs)
    if args.report is not None:
        force = args.force or _is_convert_report(args.report)
        check_output(args.report, kind="file", option="--report", force=force, inputs=inputs,
                     others=[args.library])


def _is_convert_report(path: Path) -> bool:
    """A previous run's report (which a rerun replaces), not some other file of the user's."""
    try:
        doc = json.loads(path.read_bytes()[:10_000_000])
    except (OSError, ValueError):
        return False
    return isinstance(doc, dict) and {"library", "files", "assets_detail"} <= doc.keys()


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _print_summary(report: dict[str, Any]) -> None:
    failed, skipped, merged = len(report["failed"]), len(report["skipped"]), report.get("assets_merged", 0)
    missing = report.get("files_missing", 0)
    converted = report["files"] - report["files_unchanged"] - skipped - (failed - missing)
    where = report["library"] if report.get("library_created", True) else f"{report['library']} (not created)"
    print(f"read {_plural(report['files'], 'file')} into {where} in {report['seconds']:.1f} s: "
          f"{converted} converted, {failed - missing} failed, {skipped} skipped, "
          f"{report['files_unchanged']} already there"
          + (f", {missing} named but missing" if missing else "") + "; "
          + f"{_plural(report['assets'] - merged, 'new asset')} ({report['admitted']} admitted, "
          f"{report['repaired']} repaired, {report['quarantined']} quarantined), {report['frames']} frames"
          + (f"; {_plural(merged, 'duplicate')} merged into the assets they repeat (provenance.also_from)"
             if merged else ""))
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
