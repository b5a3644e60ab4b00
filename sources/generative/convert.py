"""A generated set into a library: one admission job per motion through the sources' ingest pipeline.

Generation runs in the parent (one onnxruntime session, label by label); admission,
which with ``--check-tracking`` executes each motion in MuJoCo, runs in the jobs.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from skillmotion_io.errors import SkillMotionError, UsageError
from skillmotion_io.model import SkillAsset
from skillmotion_io.validation.codes import CODES, Severity
from skillmotion_sources.generative.assets import admit_generated, as_generator, generate_assets
from skillmotion_sources.generative.generator import Generator
from skillmotion_sources.ingest import (
    check_trackability_name,
    ingest,
    reason_key,
    status_counts,
    trackability_for,
    tracking_row,
)


@dataclass(frozen=True)
class AdmitJob:
    """One generated asset to admit in a worker (picklable; the check is built there by name)."""

    asset: SkillAsset
    trackability: str | None = None


@dataclass
class GeneratedResult:
    """One generated asset as the gate left it."""

    asset: SkillAsset
    seconds: float = 0.0


def run_admit_job(job: AdmitJob) -> GeneratedResult:
    """Admit one asset (in a worker process when there are several: the tracking check takes ~1 s)."""
    started = time.perf_counter()
    asset = admit_generated(job.asset, trackability_for(job.trackability))
    return GeneratedResult(asset=asset, seconds=time.perf_counter() - started)


def _warnings(asset: SkillAsset) -> list[str]:
    """Warning codes of the gate's validation (foot skating SKM510, accelerations SKM511): kept, not fatal."""
    ev = [e for e in asset.execution.admission.evidence if e.check == "format_validation"]
    return [c for c in (ev[0].codes if ev else ()) if c in CODES and CODES[c].severity is Severity.WARNING]


@dataclass
class GeneratedReport:
    """What :func:`convert_generated` did: counts by status and label, reasons, warnings, per asset rows."""

    library: str
    seconds: float
    generator: dict[str, Any]
    results: list[GeneratedResult] = field(default_factory=list)
    failed: list[dict[str, str]] = field(default_factory=list)  # labels whose generation raised

    def counts(self) -> Counter:
        return status_counts(self.results)

    def to_dict(self) -> dict[str, Any]:
        c = self.counts()
        rows: list[dict[str, Any]] = []
        by_label: dict[str, Counter] = {}
        for r in self.results:
            a = r.asset
            row: dict[str, Any] = {"id": a.id, "label": a.semantic.label, "status": a.status,
                                   "reasons": list(a.execution.admission.reasons), "warnings": _warnings(a),
                                   "seconds": round(r.seconds, 3)}
            tracking = tracking_row(a)
            if tracking:
                row["tracking"] = tracking
            rows.append(row)
            by_label.setdefault(a.semantic.label, Counter())[a.status] += 1
        return {"library": self.library, "seconds": round(self.seconds, 3), "generator": self.generator,
                "motions": len(self.results), "admitted": c.get("admitted", 0), "repaired": c.get("repaired", 0),
                "quarantined": c.get("quarantined", 0), "failed": len(self.failed),
                "by_label": {k: dict(v) for k, v in by_label.items()},
                "reasons": dict(Counter(reason_key(x) for r in self.results if r.asset.status == "quarantined"
                                        for x in r.asset.execution.admission.reasons)),
                "repairs": dict(Counter(e.check for r in self.results if r.asset.status == "repaired"
                                        for e in r.asset.execution.admission.evidence if e.result == "repaired")),
                "warnings": dict(Counter(w for row in rows for w in row["warnings"])),
                "failures": self.failed, "assets": rows}


def convert_generated(library: str | Path, *, per_label: int = 8, seed: int = 0,
                      trackability: str | None = None, workers: int = 1,
                      generator: Generator | Callable | str | Path | None = None,
                      labels: Iterable[str] | None = None, limit: int | None = None,
                      on_done: Callable[[GeneratedResult], None] | None = None) -> GeneratedReport:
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
    report = GeneratedReport(library=str(library), seconds=0.0,
                             generator={"name": gen.info.name, "model_file": str(gen.info.model_file or ""),
                                        "sha256": gen.info.sha256, **gen.info.details, "seed": seed,
                                        "per_label": per_label, "labels": chosen})
    assets: list[SkillAsset] = []
    for label in chosen:
        try:
            assets += generate_assets(gen, [label], per_label, seed)
        except UsageError:
            raise
        except SkillMotionError as exc:
            report.failed.append({"label": label, "error": f"{exc.code} {exc.message}"})
    if limit is not None:
        assets = assets[:limit]
    jobs = [AdmitJob(asset=a, trackability=trackability) for a in assets]
    report.results = ingest(library, run_admit_job, jobs, workers=workers, on_done=on_done)  # in asset order
    report.seconds = time.perf_counter() - started
    return report
