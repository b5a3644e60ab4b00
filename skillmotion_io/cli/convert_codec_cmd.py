"""``skillmotion convert-codec``: rewrite an asset in another container."""

from __future__ import annotations

import argparse
from pathlib import Path

from skillmotion_io.cli.common import EXIT_OK, add_json_flag, add_library_flag, load_asset, print_json
from skillmotion_io.cli.outputs import check_output
from skillmotion_io.codecs import codec_for, write_asset
from skillmotion_io.library.store import LIBRARY_SUFFIX, Library, is_library


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "convert-codec", help="rewrite an asset as Zarr (.skm.zarr/.skm.zip), MCAP (.mcap) or into a library",
        description="Read IN (an asset file, LIB#ID, or an id with --library) and write it to OUT; the "
                    "codec follows OUT's name. An OUT ending in .skm-lib (or an existing library) receives "
                    "the asset. Arrays are copied bit for bit; metadata is unchanged.")
    p.add_argument("src", metavar="IN")
    p.add_argument("dst", metavar="OUT", type=Path)
    add_library_flag(p)
    p.add_argument("--force", action="store_true", help="replace OUT if it exists")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    dst: Path = args.dst
    src_path = Path(args.src.split("#", 1)[0]) if not Path(args.src).exists() else Path(args.src)
    inputs = [src_path] + ([args.library] if args.library else [])
    into_library = dst.name.endswith(LIBRARY_SUFFIX) or is_library(dst)
    if into_library:
        check_output(dst, kind="library", inputs=inputs, option="OUT")
    else:
        codec_for(dst)  # a usage error for an unknown suffix, before anything is read or written
        check_output(dst, kind="folder" if dst.name.endswith(".skm.zarr") else "file", force=args.force,
                     inputs=inputs, option="OUT")
    where, asset = load_asset(args.src, args.library)
    if into_library:
        with Library(dst, mode="a") as lib:
            added = lib.add_many([asset], replace=args.force)
        result = {"id": asset.id, "from": where, "to": f"{dst}#{asset.id}", "written": bool(added)}
    else:
        write_asset(asset, dst)
        result = {"id": asset.id, "from": where, "to": str(dst), "written": True}
    if args.json:
        print_json(result)
    else:
        print(f"{result['from']} -> {result['to']}" + ("" if result["written"] else " (already there, unchanged)"))
    return EXIT_OK
