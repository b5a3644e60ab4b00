"""Converting many source files into a library: the work of ``skillmotion convert``.

One task per file runs in an executor (local processes or Dask); the parent commits
results to the library in batches, so an interrupted job keeps what was committed
and a rerun skips files whose content is already there.
"""

from __future__ import annotations

import glob
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from skillmotion_io.codecs import is_asset_path
from skillmotion_io.converters import get_converter
from skillmotion_io.converters.base import file_sha256
from skillmotion_io.converters.detect import damaged_file_error, detect_format
from skillmotion_io.converters.registry import is_companion
from skillmotion_io.core.errors import ConversionError, SkillMotionError
from skillmotion_io.embodiment_profiles import CANONICAL_PROFILE
from skillmotion_io.ingest.admission import admit_many, cached_trackability_checks
from skillmotion_io.ingest.aliases import load_alias_file
from skillmotion_io.ingest.asset_intake import FORMAT_ID as ASSET_FORMAT
from skillmotion_io.ingest.asset_intake import read_for_library
from skillmotion_io.kinematics import kinematics_for
from skillmotion_io.model import SkillAsset
from skillmotion_io.motion.normalize import normalize_clip
from skillmotion_io.motion.segment import segment

SOURCE_SUFFIXES = (".csv", ".npz", ".pkl")


@dataclass(frozen=True)
class SourceFile:
    path: Path
    dataset: str
    explicit: bool  # named on the command line (an unreadable one fails the job)
    licence: str | None = None


@dataclass
class FileResult:
    path: str
    format_id: str | None = None
    reason: str = ""
    assets: list[SkillAsset] = field(default_factory=list)
    error: str | None = None  # "SKMxxx message [field]"
    code: str | None = None  # the error's code
    skipped: bool = False  # of no known format, inside a directory: listed, not an error
    named: bool = False  # given on the command line rather than found in a directory


def licence_for(path: Path) -> str | None:
    """The licence a dataset folder declares (SOURCE.txt 'license:' line, or LICENSE's first line)."""
    for d in list(path.parents)[:SEARCH_DEPTH]:
        source = d / "SOURCE.txt"
        if source.is_file():
            m = re.search(r"^licen[cs]e:\s*([^\s(;,]+)", source.read_text(errors="replace"), flags=re.M | re.I)
            if m:
                return m.group(1)
        for name in ("LICENSE", "LICENSE.md", "LICENSE.txt"):
            lic = d / name
            if lic.is_file():
                head = lic.read_text(errors="replace")[:400]
                for key, spdx in (("MIT License", "MIT"), ("Apache License", "Apache-2.0")):
                    if key in head:
                        return spdx
    return None


SEARCH_DEPTH = 6
DATASET_MARKERS = ("SOURCE.txt", "LICENSE", "LICENSE.md", "DATASET_CARD.md", "manifest.json")


def dataset_for(path: Path, root: Path) -> str:
    """The dataset a file belongs to: the nearest folder that describes itself (SOURCE.txt, LICENSE, ...).

    The search goes above ``root`` (a sub-folder of a dataset still belongs to it), at most
    ``SEARCH_DEPTH`` levels.
    """
    for d in list(path.parents)[:SEARCH_DEPTH]:
        if any((d / m).is_file() for m in DATASET_MARKERS):
            return d.name
    rel = path.relative_to(root).parts
    return rel[0] if len(rel) > 1 else root.name


def expand_sources(specs: list[str]) -> tuple[list[SourceFile], list[str]]:
    """Source files named or found under ``specs``, and names that do not exist."""
    files: list[SourceFile] = []
    missing: list[str] = []
    for spec in specs:
        matches = [Path(m) for m in sorted(glob.glob(spec, recursive=True))] if any(c in spec for c in "*?[") \
            else [Path(spec)]
        if not matches or not matches[0].exists():
            missing.append(spec)
            continue
        for p in matches:
            if p.is_dir() and not is_asset_path(p):  # a .skm.zarr folder is one asset file
                stores = [d for d in p.rglob("*") if d.is_dir() and is_asset_path(d)]
                for f in sorted([*stores, *(x for x in p.rglob("*") if x.is_file() and not x.name.startswith(".")
                                            and not is_companion(x) and not any(d in x.parents for d in stores))]):
                    files.append(SourceFile(path=f, dataset=dataset_for(f, p), explicit=False,
                                            licence=licence_for(f)))
            else:
                files.append(SourceFile(path=p, dataset=dataset_for(p, p.parent), explicit=True,
                                        licence=licence_for(p)))
    return files, missing


def convert_file(source: SourceFile, format_id: str | None = None, fps: float | None = None,
                 segment_range: tuple[float, float] | None = None, levelling: bool = True,
                 trackability: str | None = None, alias_file: str | None = None) -> FileResult:
    """Detect, read, normalise (and segment, given a (min, max) duration in seconds) and admit one file.

    A file that no format detects is skipped when a directory walk found it and its name
    and leading bytes claim no format either (a README, a LICENSE); one that they claim for
    a format is a damaged file of it and fails with the parsers' reasons, as does any file
    named on the command line.

    With ``levelling`` (the default) the embodiment's model levels the clip onto the
    floor, infers contacts and runs the motion checks at admission; ``trackability``
    names registered physical checks (e.g. ``twist2`` or ``twist2,holosoma-loco``, from the runner)
    that execute each asset and its exit, one piece of evidence per tracker; ``alias_file`` applies a user's labels and aliases
    (:mod:`skillmotion_io.ingest.aliases`). Never raises for bad input.
    """
    return convert_files([source], format_id=format_id, fps=fps, segment_range=segment_range, levelling=levelling,
                         trackability=trackability, alias_file=alias_file)[0]


def convert_files(sources: list[SourceFile], format_id: str | None = None, fps: float | None = None,
                  segment_range: tuple[float, float] | None = None, levelling: bool = True,
                  trackability: str | None = None, alias_file: str | None = None) -> list[FileResult]:
    """:func:`convert_file` for many files (one executor task): every piece they give goes through the
    gate together, so a physical check that executes batches (the runner's) runs them in lockstep."""
    converted = [_convert(s, format_id, fps, segment_range, levelling, alias_file) for s in sources]
    together: list[SkillAsset] | None = []
    try:
        together = _admit(sum((ps for _, ps in converted), []), levelling, trackability)
    except Exception:  # one file's failure must cost that file only: admit file by file, errors per file
        together = None
    for result, ps in converted:
        if together is not None:
            result.assets.extend(together[:len(ps)])
            together = together[len(ps):]
        else:
            def admit_alone(result: FileResult = result, ps: list[SkillAsset] = ps) -> None:
                result.assets.extend(_admit(ps, levelling, trackability))

            _guarded(result, admit_alone)
    return [result for result, _ in converted]


def _admit(pieces: list[SkillAsset], levelling: bool, trackability: str | None) -> list[SkillAsset]:
    check = cached_trackability_checks(trackability) if trackability else None
    return admit_many(pieces, motion=levelling, trackability=check)


def _guarded(result: FileResult, work: Callable[[], object]) -> None:
    """Run ``work``; a SkillMotion error or a bug is recorded in ``result`` (never raised)."""
    try:
        work()
    except SkillMotionError as exc:
        result.code = exc.code
        result.error = f"{exc.code} {exc.message}" + (f" [{exc.field}]" if exc.field else "")
    except Exception as exc:  # a reader bug must cost one file, not the batch
        result.code = ConversionError.code
        result.error = f"{result.code} unexpected {type(exc).__name__}: {exc}"


def _convert(source: SourceFile, format_id: str | None, fps: float | None,
             segment_range: tuple[float, float] | None, levelling: bool,
             alias_file: str | None) -> tuple[FileResult, list[SkillAsset]]:
    """The file's result so far and its pieces, normalised but not yet through the gate."""
    result = FileResult(path=str(source.path), named=source.explicit)
    pieces: list[SkillAsset] = []

    def work() -> None:
        nonlocal format_id
        if is_asset_path(source.path):  # a SkillMotion asset file: validated, gated only if it never was
            asset, needs_gate = read_for_library(source.path)
            result.format_id, result.reason = ASSET_FORMAT, "a SkillMotion asset file"
            (pieces if needs_gate else result.assets).append(asset)
            return
        kinematics = kinematics_for(CANONICAL_PROFILE) if levelling else None
        if format_id is None:
            detection = detect_format(source.path)
            if detection.format_id is None:
                result.reason = detection.reason
                if detection.claimed:
                    raise damaged_file_error(source.path, detection, fps)
                result.skipped = not source.explicit
                if source.explicit:
                    result.code = ConversionError.code
                    result.error = f"{result.code} no known format: {detection.reason}"
                return
            format_id, result.reason = detection.format_id, detection.reason
        else:
            result.reason = "given with --format"
        result.format_id = format_id
        converter = get_converter(format_id)
        for clip in converter.read(source.path, fps=fps):
            asset = normalize_clip(clip, dataset=source.dataset, licence=source.licence,
                                   converter=converter.format_id, converter_version=converter.version,
                                   kinematics=kinematics)
            if alias_file:
                asset = load_alias_file(alias_file).apply(asset, source.path)
            pieces.extend(segment(asset, min_s=segment_range[0], max_s=segment_range[1]) if segment_range
                          else [asset])

    _guarded(result, work)
    return result, pieces


def converted_sources(entries: Mapping[str, Any]) -> set[tuple[str, str]]:
    """(file name, SHA-256) of every source a library's assets were converted from, the duplicates
    merged into them (``provenance.also_from``) included."""
    out = set()
    for e in entries.values():
        prov = e.metadata["semantic"]["provenance"]
        for src in (prov, *prov.get("also_from", ())):
            if src.get("original_sha256") and src.get("original_file"):
                out.add((src["original_file"], src["original_sha256"]))
    return out


def already_converted(done: set[tuple[str, str]], source: Path) -> bool:
    """Whether these exact bytes under this name were converted before."""
    return bool(done) and source.is_file() and (source.name, file_sha256(source)) in done
