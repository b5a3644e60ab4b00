"""The one way a source's assets enter a library: job, admit, report.

A source describes its work as picklable jobs (:class:`Job`). Each job runs in a worker
process when there are several (a rollout is simulated; with ``--check-tracking`` every
asset is also executed by a tracker, about 1 s each), makes its asset, sends it through
the admission gate and returns a :class:`Result` holding it. The parent commits what
comes back in batches (:func:`skillmotion_io.library.batch.run_into_library`, the writer
``skillmotion convert`` uses too), so an interrupted run keeps what was committed and ids
are deterministic, so a rerun replaces. The :class:`Report` counts the outcomes; what
stays in each source is how a job makes its asset, which extra facts the gate records,
and the sections of its report (the per-asset rows).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

from skillmotion_io.ingest.admission import Trackability, cached_trackability_checks, load_trackability_checks
from skillmotion_io.library.batch import run_into_library
from skillmotion_io.model import SkillAsset

W = TypeVar("W")


@dataclass(frozen=True)
class Job(Generic[W]):
    """One asset to make and admit in a worker: the source's ``work`` (picklable: a rollout to run, an asset
    already generated) and the trackability checks by name, built in the worker (:func:`trackability_for`)."""

    work: W
    trackability: str | None = None


@dataclass
class Result:
    """One job's gated asset, or the error it failed with (a job's failure costs that job, not the batch)."""

    name: str
    asset: SkillAsset | None = None
    error: str | None = None
    seconds: float = 0.0


@dataclass(frozen=True)
class Report:
    """What a source command did: its results in job order, counted by the gate's status, and the source's
    own sections of the document (per-asset rows, reasons), made from the results when the run ends."""

    library: str
    seconds: float
    counted_as: str  # what the document calls the results ("rollouts", "motions")
    results: tuple[Result, ...]
    header: Mapping[str, Any] = field(default_factory=dict)  # before the counts (the generator's card)
    failed: tuple[Mapping[str, str], ...] = ()  # work that failed before it became a job (a label's generation)
    sections: Mapping[str, Any] = field(default_factory=dict)  # after the counts

    def counts(self) -> Counter:
        return status_counts(self.results)

    def to_dict(self) -> dict[str, Any]:
        c = self.counts()
        return {"library": self.library, "seconds": round(self.seconds, 3), **self.header,
                self.counted_as: len(self.results), "admitted": c.get("admitted", 0),
                "repaired": c.get("repaired", 0), "quarantined": c.get("quarantined", 0),
                "failed": c.get("failed", 0) + len(self.failed), **self.sections}


def check_trackability_name(name: str | None) -> None:
    """Load the named checks (``twist2`` or ``twist2,holosoma-loco``) once in the parent, so an unknown
    name is a usage error before any work."""
    if name:
        load_trackability_checks(name)


def trackability_for(name: str | None) -> Trackability | None:
    """The named checks in a worker, one per process (each holds a policy session); None for no name."""
    return cached_trackability_checks(name) if name else None


def ingest(library: str | Path, run_job: Callable[[Any], Any], jobs: Iterable[Job], *, workers: int = 1,
           on_done: Callable[[Result], None] | None = None, batched: bool = False) -> list[Result]:
    """Run every job (in ``workers`` processes), commit each result's asset to ``library``; results in job order.
    With ``batched``, ``run_job`` takes a list of jobs and returns their results (a worker's batch)."""
    return run_into_library(library, run_job, jobs, assets_of=lambda r: [r.asset] if r.asset is not None else [],
                            workers=workers, on_done=on_done, batched=batched)


def status_counts(results: Iterable[Result]) -> Counter:
    """Results by the gate's status; a job that produced no asset counts as ``failed``."""
    return Counter(r.asset.status if r.asset is not None else "failed" for r in results)


def reason_key(reason: str) -> str:
    """A reason without its measurements, to count alike ones (``SKM509 trajectory.root_pos``)."""
    return reason.split(":", 1)[0]


def tracking_row(asset: SkillAsset) -> dict[str, Any] | None:
    """The physical-trackability evidence of an asset for a report row (None when not checked)."""
    tracking = [e for e in asset.execution.admission.evidence if e.check == "physical_trackability"]
    return {"result": tracking[0].result, **tracking[0].measured} if tracking else None


__all__ = ["Job", "Report", "Result", "check_trackability_name", "ingest", "reason_key", "status_counts",
           "tracking_row", "trackability_for"]
