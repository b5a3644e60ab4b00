"""Exporting assets: which ones, where each file goes, and the report (``skillmotion export``)."""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from skillmotion_io.core.errors import SkillMotionError, UsageError
from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_io.exporters.base import ExportedFile, MotionExporter
from skillmotion_io.model.asset import SkillAsset

UNSAFE = re.compile(r"[^A-Za-z0-9._+=-]")


def relative_name(asset_id: str, suffix: str) -> Path:
    """Where an asset's file goes inside an output directory: its id as a path, each part made safe.

    ``g1_moves/J_Dance2_Salsa.csv`` becomes ``g1_moves/J_Dance2_Salsa.csv.npz``; a part
    that could climb out of the directory ("..") or is empty becomes "_".
    """
    parts = [UNSAFE.sub("_", p) for p in asset_id.split("/")]
    parts = ["_" if p in ("", ".", "..") else p for p in parts]
    return Path(*parts[:-1], parts[-1] + suffix)


@dataclass
class ExportReport(JsonRecord, order=("format_id", "output", "fps", ..., "drops"), coerce=False):
    format_id: str = field(metadata=codec(key="format"))
    output: Path
    drops: tuple[str, ...] = field(metadata=codec(key="not_carried"))
    exported: list[ExportedFile] = field(default_factory=list)
    skipped: list[dict[str, str]] = field(default_factory=list)  # not exported on purpose (quarantined)
    failed: list[dict[str, str]] = field(default_factory=list)  # could not be exported: id, code, error

    @property
    def fps(self) -> float | list[float]:
        """The rate of every exported file, or the sorted rates where they differ."""
        rates = sorted({f.fps for f in self.exported})
        return rates[0] if len(rates) == 1 else rates


@dataclass(frozen=True)
class Source:
    """One asset to export, loaded on demand (a library's assets one at a time)."""

    asset_id: str
    status: str
    load: Callable[[], SkillAsset]


def library_sources(lib: Any, select: str | None) -> Iterator[Source]:
    """The assets of an open library, in index order, whose id matches the ``select`` glob."""
    for entry in lib.entries.values():
        if select is None or fnmatch.fnmatchcase(entry.id, select):
            yield Source(entry.id, entry.status, partial(lib.get, entry.id))


def single_target(out: Path, asset_id: str, exporter: MotionExporter) -> Path:
    """The file for one asset: ``out`` itself, or a file named after the asset inside a directory ``out``."""
    if out.is_dir() or str(out).endswith(("/", "\\")):
        return out / relative_name(asset_id, exporter.suffix).name
    return out


def export_sources(sources: list[Source], exporter: MotionExporter, out: Path, *, fps: float | None,
                   single: bool, include_quarantined: bool = False,
                   on_done: Callable[[], None] | None = None) -> ExportReport:
    """Write each source with ``exporter``; one asset to a file (``single``), else a directory of files.

    In a directory, quarantined assets are skipped unless ``include_quarantined``; an asset
    that cannot be written is reported under ``failed`` and the others are still written. A
    single asset's failure raises.
    """
    report = ExportReport(exporter.format_id, out, exporter.drops)
    if not single and out.exists() and not out.is_dir():
        raise UsageError("exporting several assets needs a directory, and this is a file", path=out, field="-o")
    for src, target in zip(sources, plan_targets(sources, exporter, out, single=single,
                                                 include_quarantined=include_quarantined), strict=True):
        try:
            if target is None:
                report.skipped.append({"id": src.asset_id, "reason": "quarantined (--include-quarantined "
                                                                     "exports it)"})
                continue
            asset = src.load()
            report.exported.append(exporter.write(asset, target, fps=exporter.rate(asset, fps)))
        except UsageError:
            raise  # a wrong rate or file name is wrong for every asset
        except SkillMotionError as exc:
            if single:
                raise
            report.failed.append({"id": src.asset_id, "code": exc.code, "error": exc.message})
        finally:
            if on_done is not None:
                on_done()
    return report


def plan_targets(sources: list[Source], exporter: MotionExporter, out: Path, *, single: bool,
                 include_quarantined: bool = False) -> list[Path | None]:
    """The file each source goes to (None: skipped as quarantined), known before anything is written so that
    the command can refuse existing files first."""
    used: set[Path] = set()
    targets: list[Path | None] = []
    for src in sources:
        if single:
            targets.append(single_target(out, src.asset_id, exporter))
        elif src.status == "quarantined" and not include_quarantined:
            targets.append(None)
        else:
            targets.append(_unique(out / relative_name(src.asset_id, exporter.suffix), used))
    return targets


def _unique(path: Path, used: set[Path]) -> Path:
    """``path``, or ``NAME~2.ext`` and so on when two ids made the same name."""
    candidate, n = path, 1
    while candidate in used:
        n += 1
        candidate = path.with_name(f"{path.name[:-len(path.suffix)] if path.suffix else path.name}~{n}{path.suffix}")
    used.add(candidate)
    return candidate
