"""``skillmotion validate``: the conformance checker."""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any

from skillmotion_io.cli import args as args_
from skillmotion_io.cli.common import (
    EXIT_INVALID,
    EXIT_OK,
    EXIT_USAGE,
    add_json_flag,
    discover,
    error,
    no_input,
    print_json,
    progress,
)
from skillmotion_io.core.codes import CODES
from skillmotion_io.core.errors import UsageError
from skillmotion_io.core.findings import Finding, Report
from skillmotion_io.executor import make_executor, map_unordered
from skillmotion_io.validation.validator import ValidationOptions, validate_path

PARALLEL_THRESHOLD = 16  # below this many paths, worker start-up costs more than it saves


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate", help="check files, directories or libraries against the spec",
        description="Check SkillMotion assets (*.skm.zarr, *.skm.zip, *.mcap) and libraries (*.skm-lib) "
                    "against the spec, layer by layer: container, schema and version, arrays, embodiment, "
                    "consistency, boundaries. Each finding has a stable code (spec/SPEC.md section 11; --explain CODE "
                    "prints its rule).",
        epilog="Exit codes: 0 all valid, 1 something invalid, 2 usage error (SKM001: a PATH that does not exist). "
               "PATH may be LIB#ID, the form reports name library assets by, to check one asset. "
               "Example: skillmotion validate library.skm-lib --select SKM3,SKM501 --json")
    p.add_argument("paths", nargs="*", metavar="PATH", help="asset files, directories (searched) or libraries")
    p.add_argument("--explain", metavar="CODE",
                   help="print what finding CODE means: its rule, section and layer from the spec's own table")
    add_json_flag(p)
    p.add_argument("--strict", action="store_true", help="warnings make a file invalid too")
    p.add_argument("--motion", action="store_true",
                   help="also run layer 6: forward kinematics against the floor (ground penetration, foot "
                        "skating, accelerations); needs the robot model (skillmotion assets fetch mjlab)")
    p.add_argument("--select", metavar="CODES", help="comma-separated codes or prefixes to report (e.g. SKM3,SKM501)")
    p.add_argument("--workers", type=args_.WORKERS, default=None, help="parallel worker processes (default: CPU count)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask distributed scheduler instead")
    p.add_argument("--quiet", "-q", action="store_true", help="print only invalid files and the summary")
    p.set_defaults(func=run)


def _validate_one(target: tuple[Path, str | None], options: ValidationOptions) -> list[dict[str, Any]]:
    path, asset_id = target
    reports = [r.to_dict(strict=options.strict) for r in validate_path(path, options)]
    return reports if asset_id is None else [r for r in reports if r["id"] == asset_id]


def targets(specs: list[str]) -> list[tuple[Path, str | None]]:
    """What to check: each path (folders searched), or a library and one asset id for ``LIB#ID`` (the form
    validate prints). A path that does not exist is a usage error (SKM001), as in every command."""
    from skillmotion_io.library.store import Library, is_library

    out: list[tuple[Path, str | None]] = []
    for spec in specs:
        path = Path(spec)
        if not path.exists() and "#" in spec:
            lib_path, asset_id = spec.split("#", 1)
            if not Path(lib_path).exists():
                raise no_input(lib_path, "no such library")
            if not is_library(lib_path):
                raise UsageError("not a library (LIB#ID names an asset in a library folder)", path=lib_path)
            with Library(lib_path) as lib:
                lib.entry(asset_id)  # an unknown id: SKM602, naming similar ids
            out.append((Path(lib_path), asset_id))
        elif not path.exists() and not path.is_symlink():
            raise no_input(spec)
        else:
            out.extend((p, None) for p in discover([spec]))
    return out


def parse_select(text: str | None) -> tuple[str, ...] | None:
    if not text:
        return None
    selectors = tuple(s.strip().upper() for s in text.split(",") if s.strip())
    unknown = [s for s in selectors if not any(code.startswith(s) for code in CODES)]
    if unknown:
        raise ValueError(f"--select: no finding code starts with {', '.join(unknown)}")
    return selectors


def _explain(code: str, as_json: bool) -> int:
    from skillmotion_io.validation.explain import explain, format_explanation

    explanation = explain(code)
    if as_json:
        print_json(explanation.to_dict())
    else:
        print(format_explanation(explanation))
    return EXIT_OK


def run(args: argparse.Namespace) -> int:
    if args.explain:
        return _explain(args.explain, args.json)
    if not args.paths:
        error("validate: give at least one PATH (or --explain CODE)")
        return EXIT_USAGE
    try:
        select = parse_select(args.select)
    except ValueError as exc:
        raise UsageError(str(exc), field="--select") from None
    options = ValidationOptions(select=select, strict=args.strict, motion=args.motion)
    paths = targets(args.paths)
    if not paths:
        raise UsageError("no SkillMotion assets or libraries found under " + ", ".join(args.paths), code="SKM001")
    started = time.perf_counter()
    bar = progress(len(paths), "validating")
    workers = args.workers if len(paths) >= PARALLEL_THRESHOLD or args.scheduler else 1
    with make_executor(workers, args.scheduler) as executor:
        nested = map_unordered(partial(_validate_one, options=options), paths, executor,
                               on_done=lambda _: bar.update(1))
    bar.close()
    reports = [r for group in nested for r in group]
    invalid = [r for r in reports if not r["valid"]]
    if args.json:
        print_json(reports)
    else:
        _print_text(reports, quiet=args.quiet)
        elapsed = time.perf_counter() - started
        print(f"{len(reports)} assets checked in {elapsed:.2f} s: {len(reports) - len(invalid)} valid, "
              f"{len(invalid)} invalid{' (strict)' if args.strict else ''}")
    return EXIT_INVALID if invalid else EXIT_OK


def _print_text(reports: list[dict[str, Any]], *, quiet: bool) -> None:
    out = sys.stdout
    for data in reports:
        report = Report(path=data["path"], asset_id=data["id"],
                        findings=[Finding.from_dict(f) for f in data["findings"]])
        if quiet and data["valid"]:
            continue
        status = "ok" if data["valid"] else "INVALID"
        out.write(f"{status:7} {report.path}\n")
        for f in report.findings:
            out.write(f"        {f.code} {f.severity:7} {f.field or '-'}: {f.message}\n")
