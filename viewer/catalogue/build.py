"""Build the catalogue site of a library: one record and one preview file per asset.

Assets are read through the public library API (ids, statuses, assets) in batches on the
shared executor; each batch computes its cards' quality flags and previews from the same
forward kinematics and writes the preview files. The site is assembled in a temporary
directory that replaces the output in one step, so a failed build leaves the previous
catalogue as it was.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import resources
from pathlib import Path
from typing import Any

from skillmotion_io.atomic import atomic_directory
from skillmotion_io.cli.common import no_input
from skillmotion_io.cli.outputs import cannot_write
from skillmotion_io.core.errors import UsageError
from skillmotion_io.executor import batch_size_for, make_executor, map_batched
from skillmotion_io.kinematics import kinematics_for
from skillmotion_io.library.store import Library
from skillmotion_io.version import LIBRARY_VERSION
from skillmotion_viewer.catalogue.preview import encode_points, preview_points, skeleton_for
from skillmotion_viewer.catalogue.quality import FLAGS, flags_record, quality_flags
from skillmotion_viewer.catalogue.records import card_record

KIND = "skillmotion-catalogue"
SUMMARY_FILE = "catalogue.json"
STATIC_FILES = ("index.html", "catalogue.js", "catalogue.css")
PREVIEW_DIR = "previews"
DEFAULT_PROFILE = "unitree_g1_29dof"  # an empty library's page still names the skeleton it would draw


@dataclass(frozen=True)
class CardJob:
    """One asset to catalogue: its library, id, and the number its preview file is named by."""

    library: str
    asset_id: str
    number: int


@dataclass(frozen=True)
class Card:
    """What a worker returns for one asset: its card and its preview file's text (None: no preview). Workers
    write nothing, so a Dask cluster's workers need no access to the site folder."""

    record: dict[str, Any]
    preview: str | None


@dataclass(frozen=True)
class CatalogueSummary:
    site: str
    library: str
    assets: int
    previews: int
    seconds: float
    size_bytes: int
    by_status: dict[str, int]
    flagged: dict[str, int]

    def to_dict(self) -> dict[str, Any]:
        return {"kind": KIND, "site": self.site, "library": self.library, "assets": self.assets,
                "previews": self.previews, "seconds": round(self.seconds, 2), "size_bytes": self.size_bytes,
                "by_status": self.by_status, "flagged": self.flagged}


def card_batch(jobs: list[CardJob]) -> list[Card]:
    """The cards of one batch of assets (one library read)."""
    if not jobs:
        return []
    out = []
    with Library(jobs[0].library) as lib:
        assets = lib.get_many([j.asset_id for j in jobs])
    for job, asset in zip(jobs, assets):
        kinematics = kinematics_for(asset.execution.embodiment)
        record = card_record(asset)
        record["n"] = job.number
        record.update(flags_record(quality_flags(asset, kinematics)))
        skeleton = skeleton_for(kinematics)
        preview = None
        if len(skeleton.names) >= 2:
            points, rate = preview_points(asset, kinematics, skeleton)
            record["preview"] = {"frames": int(points.shape[0]), "fps": round(rate, 3)}
            preview = f"SKM.preview({job.number},{json.dumps(encode_points(points))});\n"
        out.append(Card(record, preview))
    return out


def _runs_for(records: list[dict[str, Any]], runs: Mapping[str, Sequence[Path]], site: Path) -> None:
    """Links to each asset's recorded runs, relative to where the site will be."""
    for r in records:
        files = runs.get(r["id"], ())
        if files:
            r["runs"] = [os.path.relpath(Path(f).resolve(), site.resolve()) for f in files]


def find_runs(folder: Path, ids: Sequence[str]) -> dict[str, list[Path]]:
    """The ``.rrd`` and ``.mcap`` logs under ``folder`` named as ``skillmotion run`` names them
    (``<asset id as a file name>.<tracker>.s<seed>...``), by asset id."""
    from skillmotion_runner.jobs import safe_name

    if not folder.is_dir():
        raise no_input(folder, "no such folder of recorded runs") if not folder.exists() else \
            UsageError("--runs names a file; it takes the folder the runs were logged into", path=folder,
                       field="runs")
    stems = {safe_name(i) + ".": i for i in ids}
    found: dict[str, list[Path]] = {}
    for path in sorted(p for p in folder.rglob("*") if p.suffix in (".rrd", ".mcap") and p.is_file()):
        for stem in sorted((s for s in stems if path.name.startswith(s)), key=len, reverse=True)[:1]:
            found.setdefault(stems[stem], []).append(path)
    return found


def refuse_foreign(out: Path) -> None:
    """The output is replaced only when it is missing, empty, or an earlier catalogue: never another folder."""
    if not out.exists():
        return
    if not out.is_dir():
        raise cannot_write(out, "a file is in the way of the catalogue folder", "-o")
    summary = out / SUMMARY_FILE
    try:
        earlier = json.loads(summary.read_text()).get("kind") == KIND if summary.is_file() else False
    except (OSError, ValueError):
        earlier = False
    if not earlier and any(out.iterdir()):
        raise cannot_write(out, f"a folder that is not empty and not a catalogue (no {SUMMARY_FILE})", "-o")


def _page_data(library: Path, records: list[dict[str, Any]], skeleton: dict[str, Any]) -> dict[str, Any]:
    return {"library": str(library), "built": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "version": LIBRARY_VERSION, "flags": list(FLAGS), "skeleton": skeleton, "assets": records}


def write_page(site: Path, library: Path, records: list[dict[str, Any]], skeleton: dict[str, Any]) -> None:
    """The page itself: its static files and ``data.js`` holding every card (the preview files are apart)."""
    doc = json.dumps(_page_data(library, records, skeleton), separators=(",", ":"))
    # a JSON string parsed by JSON.parse loads faster than the same object as a JavaScript literal
    (site / "data.js").write_text(f"SKM.load(JSON.parse({json.dumps(doc)}));\n")
    static = resources.files("skillmotion_viewer.catalogue") / "static"
    for name in STATIC_FILES:
        (site / name).write_bytes((static / name).read_bytes())


def _size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def build_catalogue(library: Path, out: Path, *, runs: Mapping[str, Sequence[Path]] | None = None,
                    workers: int | None = None, scheduler: str | None = None) -> CatalogueSummary:
    """Write the catalogue of ``library`` to ``out``, replacing an earlier catalogue there (the command
    asks for ``--force`` first); any other folder in the way is refused."""
    start = time.perf_counter()
    refuse_foreign(out)
    with Library(library) as lib:
        ids = lib.ids()
        profile = lib.entry(ids[0]).metadata["execution"]["embodiment"] if ids else DEFAULT_PROFILE
    with atomic_directory(out) as tmp:
        (tmp / PREVIEW_DIR).mkdir()
        jobs = [CardJob(str(library), aid, n) for n, aid in enumerate(ids)]

        def write_preview(card: Card) -> None:
            if card.preview is not None:
                (tmp / PREVIEW_DIR / f"{card.record['n']}.js").write_text(card.preview)

        with make_executor(workers, scheduler) as executor:
            size = batch_size_for(len(jobs), executor, workers, most=32)
            records = [c.record for c in map_batched(card_batch, jobs, executor, size, on_done=write_preview)]
        _runs_for(records, runs or {}, out)
        write_page(tmp, library, records, skeleton_for(kinematics_for(profile)).to_dict())
        by_status: dict[str, int] = {}
        for r in records:
            by_status[r["status"]] = by_status.get(r["status"], 0) + 1
        flagged = {f: sum(f in r["flags"] for r in records) for f in FLAGS}
        summary = CatalogueSummary(site=str(out), library=str(library), assets=len(records),
                                   previews=sum("preview" in r for r in records),
                                   seconds=time.perf_counter() - start, size_bytes=_size(tmp),
                                   by_status=dict(sorted(by_status.items())), flagged=flagged)
        (tmp / SUMMARY_FILE).write_text(json.dumps(summary.to_dict(), indent=1))
    return summary
