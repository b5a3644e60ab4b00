"""``skillmotion export``: assets (a composed sequence among them) written in the field's motion formats."""

from __future__ import annotations

import argparse
import sys
import textwrap
from functools import partial
from pathlib import Path
from typing import Any

from skillmotion_io.cli import args as args_
from skillmotion_io.cli.common import (
    EXIT_INVALID,
    EXIT_OK,
    add_json_flag,
    error,
    load_asset,
    print_json,
    progress,
)
from skillmotion_io.cli.outputs import check_output, refuse_existing
from skillmotion_io.core.errors import SkillMotionError, UsageError
from skillmotion_io.exporters import available_exporters, get_exporter
from skillmotion_io.exporters.job import ExportReport, Source, export_sources, library_sources, plan_targets
from skillmotion_io.library.store import Library, is_library
from skillmotion_io.model.asset import SkillAsset

WIDTH = 100


def _formats_text() -> str:
    lines = []
    for format_id, cls in available_exporters().items():
        rate = f"{cls.default_fps:g} Hz" if cls.default_fps else "the asset's rate"
        lines.append(textwrap.fill(f"{format_id} ({cls.suffix}, default {rate}): {cls.description}. Not carried, "
                                   f"dropped on purpose: {'; '.join(cls.drops)}.", WIDTH, subsequent_indent="  "))
    return "\n".join(lines)


def register(sub: argparse._SubParsersAction) -> None:
    formats = ", ".join(available_exporters())
    p = sub.add_parser(
        "export", help="write assets (composed sequences too) as BeyondMimic/mjlab, holosoma, Unitree CSV or GMR files",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=textwrap.fill("Write SkillMotion assets in a motion format of the field, so that its tools (mjlab and "
                    "BeyondMimic tracking, holosoma, Unitree's CSV tools, TWIST2/GMR) can use them. SRC is an "
                    "asset file, LIB#ID, an id with --library LIB, or a library (every asset in it, or those "
                    "--select matches; quarantined assets are skipped unless --include-quarantined). One asset "
                    "goes to the file OUT (or into OUT when it is a directory); several go into the directory "
                    "OUT, one file per asset named after its id. The motion is resampled to the format's rate "
                    "(joints linearly, the root orientation by slerp, velocities by central differences); body "
                    "states come from forward kinematics of the mjlab G1 model, in its body order. Each file "
                    "is written atomically. What a format cannot hold is left out on purpose and listed "
                    "below and in the report.", WIDTH) + "\n\nFormats:\n" + _formats_text(),
        epilog="Exit codes: 0 every selected asset written, 1 an asset could not be read or written (the others "
               "still are; the report lists it with its code, SKM107 for damaged data), 2 usage error (unknown "
               "format, a rate the format is not written at, an output name without the format's suffix, an "
               "existing output file without --force: SKM002, an output inside a library or an input: SKM003).")
    p.add_argument("sources", nargs="+", metavar="SRC", help="asset file, LIB#ID, ID (with --library) or library")
    p.add_argument("--library", "-L", type=Path, metavar="LIB", help="a library: SRC may then be asset ids in it")
    p.add_argument("--format", "-f", required=True, metavar="F", help=f"the format to write: {formats}")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="output file or directory")
    p.add_argument("--fps", type=args_.RATE, help="rate to write at (default: the format's, see above)")
    p.add_argument("--select", metavar="GLOB", help="with a library: only ids matching this glob (e.g. 'composed/*')")
    p.add_argument("--include-quarantined", action="store_true",
                   help="with a library: also export assets the admission gate quarantined")
    p.add_argument("--force", action="store_true", help="replace existing output files (and their sidecars)")
    add_json_flag(p)
    p.set_defaults(func=run)


def _same(asset: SkillAsset) -> SkillAsset:
    return asset


def _resolve(specs: list[str], library: Path | None, select: str | None, stack: list[Library]
             ) -> tuple[list[Source], bool, list[dict[str, str]]]:
    """The assets named by ``specs``, whether exactly one asset was named (not a library), and the named
    files that could not be read (with several sources each fails alone, as a damaged library asset does)."""
    sources: list[Source] = []
    failed: list[dict[str, str]] = []
    single = len(specs) == 1
    libraries = 0
    for spec in specs:
        path = Path(spec)
        if is_library(path) and "#" not in spec and (library is None or path.exists()):
            lib = Library(path)
            stack.append(lib)
            sources.extend(library_sources(lib, select))
            single, libraries = False, libraries + 1
            continue
        try:
            _, asset = load_asset(spec, library)
        except UsageError:
            raise  # a missing file or library: the command line is wrong
        except SkillMotionError as exc:
            if single:
                raise
            failed.append({"id": spec, "code": exc.code, "error": exc.message})
            continue
        sources.append(Source(asset.id, asset.status, partial(_same, asset)))
    if select is not None and not libraries:
        raise UsageError("--select picks assets of a library: name a library as SRC", field="--select")
    return sources, single, failed


def _check_outputs(args: argparse.Namespace, exporter: Any, sources: list[Source], single: bool) -> None:
    """The output policy (``cli.outputs``) before anything is written: outside libraries and inputs, a
    directory for several assets, and no existing file (or sidecar) replaced without --force."""
    out: Path = args.output
    inputs = [Path(s.split("#", 1)[0]) for s in args.sources] + ([args.library] if args.library else [])
    check_output(out, kind="directory" if out.is_dir() or not single else "file", force=args.force,
                 inputs=inputs)
    if not single and not out.exists() and out.name.lower().endswith(exporter.suffix):
        raise UsageError(f"several assets go into a folder, one file each, and {out.name} is named like one "
                         f"{exporter.suffix} file: name a folder", path=out, field="-o")
    targets = [t for t in plan_targets(sources, exporter, out, single=single,
                                       include_quarantined=args.include_quarantined) if t is not None]
    refuse_existing([f for t in targets for f in exporter.files_for(t)], force=args.force)


def run(args: argparse.Namespace) -> int:
    exporter = get_exporter(args.format)
    opened: list[Library] = []
    try:
        sources, single, unreadable = _resolve(args.sources, args.library, args.select, opened)
        if not sources and not unreadable:
            raise UsageError("nothing to export: the library holds no asset" + (
                f" matching {args.select!r}" if args.select else ""), field="SRC")
        _check_outputs(args, exporter, sources, single)
        bar = progress(len(sources), "exporting")
        try:
            report = export_sources(sources, exporter, args.output, fps=args.fps, single=single,
                                    include_quarantined=args.include_quarantined, on_done=lambda: bar.update(1))
        finally:
            bar.close()
        report.failed[:0] = unreadable
    finally:
        for lib in opened:
            lib.close()
    if args.json:
        print_json(report.to_dict())
    else:
        _print(report)
    for f in report.failed:
        error(f"{f['id']}: {f['code']} {f['error']}")
    return EXIT_INVALID if report.failed else EXIT_OK


def _print(report: ExportReport) -> None:
    doc = report.to_dict()
    rates = doc["fps"] if isinstance(doc["fps"], list) else [doc["fps"]]
    rate = "/".join(f"{r:g}" for r in rates) or "-"
    print(f"exported {len(report.exported)} asset{'s' if len(report.exported) != 1 else ''} as {report.format_id} "
          f"at {rate} Hz to {report.output}" + (f"; {len(report.skipped)} skipped" if report.skipped else "")
          + (f"; {len(report.failed)} failed" if report.failed else ""))
    for f in report.exported[:20]:
        print(f"  {f.asset_id} -> {f.path} ({f.frames} frames)")
    if len(report.exported) > 20:
        print(f"  ... and {len(report.exported) - 20} more")
    for s in report.skipped[:20]:
        print(f"  skipped {s['id']}: {s['reason']}")
    print(f"  not carried by {report.format_id}: {'; '.join(report.drops)}", file=sys.stdout)
