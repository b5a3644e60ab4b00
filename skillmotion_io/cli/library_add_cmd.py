"""``skillmotion library add`` and ``library upgrade``: asset files into a library, and a 0.2 library to 0.3."""

from __future__ import annotations

import argparse
from pathlib import Path

from skillmotion_io.cli.common import EXIT_INVALID, EXIT_OK, error, no_input, print_json
from skillmotion_io.core.errors import SkillMotionError
from skillmotion_io.model import SkillAsset


def register(lsub: argparse._SubParsersAction) -> None:
    add = lsub.add_parser(
        "add", help="add SkillMotion asset files (.skm.zip, .skm.zarr, .mcap) to a library",
        description="Read each asset file (or every asset file under a folder), validate it fully (every layer, "
                    "its content checksum included), gate it like a converted clip if it was never gated, and "
                    "add the valid ones to LIB in one commit (created if missing). Assets already admitted, "
                    "repaired or quarantined keep the admission and evidence they carry. An asset whose id is "
                    "already in LIB with the same content is left as it is; with other content it needs --replace.",
        epilog="Exit codes: 0 every file added (or already there), 1 a file failed validation or could not be "
               "read (the others are added all the same), 2 usage error (no such file: SKM001).")
    add.add_argument("library", type=Path, metavar="LIB")
    add.add_argument("files", nargs="+", type=Path, metavar="FILE")
    add.add_argument("--replace", action="store_true", help="replace assets of the same id and other content")
    add.add_argument("--no-levelling", dest="levelling", action="store_false",
                     help="gate never-gated assets without the robot model's motion checks")
    add.add_argument("--json", action="store_true",
                     help="print {library, added, unchanged, failed: [{path, code, error}], assets} as JSON")
    add.set_defaults(func=run_add)
    up = lsub.add_parser(
        "upgrade", help="migrate a format-0.2 library (index.json) to format 0.3 (columnar index), losslessly",
        description="Rewrite the index of LIB in format 0.3: the entries as a Parquet checkpoint, the metadata "
                    "documents in a metadata file, the embodiment fields once per partition, then the first "
                    "commit record (the commit point). The partition arrays are not touched. The migrated "
                    "library is read back and every asset's content and metadata checksums compared with the "
                    "old index's before index.json is removed. A kill at any point leaves the 0.2 library or "
                    "the 0.3 one. A 0.3 library is left as it is.",
        epilog="Exit codes: 0 upgraded (or already 0.3), 1 an unreadable library (SKM601), 2 usage error.")
    up.add_argument("library", type=Path, metavar="LIB")
    up.add_argument("--json", action="store_true", help="print the figures as JSON: formats, assets, checksums "
                                                        "equal, index bytes before and after, seconds")
    up.set_defaults(func=run_upgrade)


def run_add(args: argparse.Namespace) -> int:
    from skillmotion_io.ingest.admission import admit_many
    from skillmotion_io.ingest.asset_intake import asset_files, read_for_library
    from skillmotion_io.library.store import Library, is_library

    missing = [p for p in args.files if not p.exists()]
    if missing:
        raise no_input(", ".join(map(str, missing)))
    files, other = asset_files(args.files)
    failed = [{"path": str(p), "code": "SKM101", "error": "not a SkillMotion asset file (.skm.zip, .skm.zarr, "
               ".mcap) nor a folder holding one: convert source formats with 'skillmotion convert'"} for p in other]
    ready: list[SkillAsset] = []
    to_gate: list[SkillAsset] = []
    for path in files:
        try:
            asset, needs_gate = read_for_library(path)
        except SkillMotionError as exc:
            failed.append({"path": str(path), "code": exc.code, "error": f"{exc.code} {exc.message}"})
            continue
        (to_gate if needs_gate else ready).append(asset)
    assets = ready + admit_many(to_gate, motion=args.levelling)
    added, total = 0, 0
    if assets:
        with Library(args.library, mode="a") as lib:
            added = lib.add_many(assets, replace=args.replace)
            total = len(lib)
    elif is_library(args.library):
        with Library(args.library) as lib:
            total = len(lib)
    doc = {"library": str(args.library), "added": added, "unchanged": len(assets) - added, "failed": failed,
           "assets": total}
    if args.json:
        print_json(doc)
    else:
        for f in failed:
            error(f"{f['path']}: {f['error']}")
        print(f"added {added} assets to {args.library} ({doc['unchanged']} already there, {len(failed)} failed); "
              f"it holds {total}")
    return EXIT_INVALID if failed else EXIT_OK


def run_upgrade(args: argparse.Namespace) -> int:
    from skillmotion_io.library.upgrade import upgrade_library

    doc = upgrade_library(args.library).to_dict()
    if args.json:
        print_json(doc)
    elif doc["format_before"] == doc["format_after"]:
        print(f"{doc['library']}: already format {doc['format_after']} ({doc['assets']} assets)")
    else:
        print(f"upgraded {doc['library']} from format {doc['format_before']} to {doc['format_after']} in "
              f"{doc['seconds']:.2f} s: {doc['assets']} assets, checksums equal for {doc['checksums_equal']}; index "
              f"{doc['index_bytes_before'] / 1e6:.2f} -> {doc['index_bytes_after'] / 1e6:.2f} MB")
    return EXIT_OK
