"""A generated set into a library: one admission job per motion through the sources' ingest pipeline.

Generation runs in the parent (one onnxruntime session, label by label); admission,
which with ``--check-tracking`` executes each motion in MuJoCo, runs in the jobs.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from skillmotion_io.core.codes import CODES, Severity
from skillmotion_io.core.errors import SkillMotionError, UsageError
from skillmotion_io.model import SkillAsset
from skillmotion_sources.generative.assets import admit_generated, as_generator, generate_assets
from skillmotion_sources.generative.generator import Generator
from skillmotion_sources.source_intake import (
    Job,
    Report,
    Result,
    check_trackability_name,
    ingest,
    reason_key,
    trackability_for,
    tracking_row,
)


def run_admit_job(job: Job[SkillAsset]) -> Result:
    """Admit one generated asset (in a worker process when there are several: the tracking check takes ~1 s)."""
    started = time.perf_counter()
    asset = admit_generated(job.work, trackability_for(job.trackability))
    return Result(name=job.work.id, asset=asset, seconds=time.perf_counter() - started)


def _warnings(asset: SkillAsset) -> list[str]:
    """Warning codes of the gate's validation (foot skating SKM510, accelerations SKM511): kept, not fatal."""
    ev = [e for e in asset.execution.admission.evidence if e.check == "format_validation"]
    return [c for c in (ev[0].codes if ev else ()) if c in CODES and CODES[c].severity is Severity.WARNING]


def generate_labels(gen: Generator, labels: Iterable[str], per_label: int, seed: int
                    ) -> tuple[list[SkillAsset], list[dict[str, str]]]:
    """``per_label`` assets of each label (not yet admitted), and the labels whose generation failed, each with
    its error: one label's failure costs that label, not the set (a usage error still raises)."""
    assets: list[SkillAsset] = []
    failed: list[dict[str, str]] = []
    for label in labels:
        try:
            assets += generate_assets(gen, [label], per_label, seed)
        except UsageError:
            raise
        except SkillMotionError as exc:
            failed.append({"label": label, "error": f"{exc.code} {exc.message}"})
    return assets, failed


def _sections(results: list[Result], failed: list[dict[str, str]]) -> dict[str, Any]:
    """The generate report's own sections: counts by label, reasons, repairs and warnings by kind, the labels
    that failed, and per asset its status, reasons and warnings."""
    rows: list[dict[str, Any]] = []
    by_label: dict[str, Counter] = {}
    gated = [(r, r.asset) for r in results if r.asset is not None]  # every job returns its asset
    for r, a in gated:
        row: dict[str, Any] = {"id": a.id, "label": a.semantic.label, "status": a.status,
                               "reasons": list(a.execution.admission.reasons), "warnings": _warnings(a),
                               "seconds": round(r.seconds, 3)}
        tracking = tracking_row(a)
        if tracking:
            row["tracking"] = tracking
        rows.append(row)
        by_label.setdefault(a.semantic.label, Counter())[a.status] += 1
    return {"by_label": {k: dict(v) for k, v in by_label.items()},
            "reasons": dict(Counter(reason_key(x) for _, a in gated if a.status == "quarantined"
                                    for x in a.execution.admission.reasons)),
            "repairs": dict(Counter(e.check for _, a in gated if a.status == "repaired"
                                    for e in a.execution.admission.evidence if e.result == "repaired")),
            "warnings": dict(Counter(w for row in rows for w in row["warnings"])),
            "failures": failed, "assets": rows}


def convert_generated(library: str | Path, *, per_label: int = 8, seed: int = 0,
                      trackability: str | None = None, workers: int = 1,
                      generator: Generator | Callable | str | Path | None = None,
                      labels: Iterable[str] | None = None, limit: int | None = None,
                      on_done: Callable[[Result], None] | None = None) -> Report:
    """Generate ``per_label`` motions per label, admit each and add it to ``library`` (as ``convert_rollouts``).

    Every asset goes through the library gate with motion checks (``trackability``
    names a registered physical check such as ``twist2``). Quarantined assets are
    stored too, with their reasons. ``limit`` keeps only the first motions (in label
    order, then index), e.g. to track-check a handful. ``workers > 1`` admits in
    processes. Ids are deterministic, so a rerun replaces.
    """
    started = time.perf_counter()
    check_trackability_name(trackability)
    gen = as_generator(generator)
    chosen = list(labels) if labels else list(gen.labels)
    generator_doc = {"name": gen.info.name, "model_file": str(gen.info.model_file or ""), "sha256": gen.info.sha256,
                     **gen.info.details, "seed": seed, "per_label": per_label, "labels": chosen}
    assets, failed = generate_labels(gen, chosen, per_label, seed)
    if limit is not None:
        assets = assets[:limit]
    jobs = [Job(a, trackability=trackability) for a in assets]
    results = ingest(library, run_admit_job, jobs, workers=workers, on_done=on_done)  # in asset order
    return Report(library=str(library), seconds=time.perf_counter() - started, counted_as="motions",
                  results=tuple(results), header={"generator": generator_doc}, failed=tuple(failed),
                  sections=_sections(results, failed))
