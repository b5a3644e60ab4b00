"""Conventions every subcommand shares (SPEC.md section 10): JSON, progress, exit codes."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import orjson

from skillmotion_io.codecs import is_asset_path
from skillmotion_io.codecs.mcap_asset import is_run_log
from skillmotion_io.core.errors import UsageError
from skillmotion_io.io import read_asset
from skillmotion_io.library.store import Library, is_library
from skillmotion_io.model.asset import SkillAsset

if TYPE_CHECKING:
    from tqdm import tqdm

EXIT_OK, EXIT_INVALID, EXIT_USAGE = 0, 1, 2
CODE_NO_INPUT = "SKM001"  # a named input (file, folder, library) does not exist: the same code in every command
_documents = [0]


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print only JSON on stdout (for scripts)")


def add_library_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--library", "-L", metavar="LIB", type=Path,
                        help="a library store: positional arguments may then be asset ids in it")


def print_json(obj: Any) -> None:
    """``obj`` as one JSON document on stdout; keys that are not strings (a dataset of None in a count
    by dataset, an integer) are written as ``json.dumps`` writes them (``"null"``, ``"3"``)."""
    option = orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS
    sys.stdout.write(orjson.dumps(obj, option=option).decode() + "\n")
    _documents[0] += 1


def documents_printed() -> int:
    """How many JSON documents this process printed (a failure after one prints no second one)."""
    return _documents[0]


def no_input(path: str | Path, what: str = "no such file or directory") -> UsageError:
    """The error for a named input that does not exist (SKM001, exit 2), the same in every command."""
    return UsageError(what, code=CODE_NO_INPUT, path=path)


def interactive() -> bool:
    return sys.stdout.isatty() and sys.stderr.isatty()


def progress(total: int, desc: str) -> tqdm:
    """A progress bar on a terminal; silent when output goes to a file or a pipe (tqdm imported here: every
    command imports this module, few show a bar)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="file", file=sys.stderr, disable=not interactive() or total < 2,
                leave=False)


def error(message: str) -> None:
    sys.stderr.write(f"skillmotion: {message}\n")


def load_asset(spec: str, library: Path | None) -> tuple[str, SkillAsset]:
    """An asset from a path, or from an id when ``--library`` is given."""
    path = Path(spec)
    if library is not None and not path.exists():
        if not Path(library).exists():
            raise no_input(library, "no such library")
        with Library(library) as lib:
            return f"{library}#{spec}", lib.get(spec)
    if "#" in spec and not path.exists():
        lib_path, asset_id = spec.split("#", 1)
        if not Path(lib_path).exists():
            raise no_input(lib_path, "no such library")
        with Library(lib_path) as lib:
            return spec, lib.get(asset_id)
    if not path.exists():
        raise no_input(spec, "no such file (to name an asset by id, add --library LIB)")
    return spec, read_asset(path)


def discover(paths: list[str]) -> Iterator[Path]:
    """Asset files and libraries named by ``paths``; directories are searched recursively."""
    for spec in paths:
        p = Path(spec)
        if not p.is_dir() or is_asset_path(p) or is_library(p):
            yield p
            continue
        yield from _walk(p)


def _walk(directory: Path) -> Iterator[Path]:
    for child in sorted(directory.iterdir()):
        if child.name.startswith("."):
            continue  # temporary names of unfinished atomic writes start with a dot
        if is_library(child) or (is_asset_path(child) and not is_run_log(child)):
            yield child  # a runner's execution log (.mcap) in the folder is not an asset
        elif child.is_dir():
            yield from _walk(child)
