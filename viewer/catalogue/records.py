"""What a catalogue card says about one asset, read from the asset as the library returns it.

Everything here comes from the asset's own descriptors (semantic, execution, boundary); the
motion's quality flags are computed from its arrays in :mod:`skillmotion_viewer.catalogue.quality`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_io.ingest.admission import RAN, TRACKABILITY_CHECK, evidence_tracker
from skillmotion_io.model import SkillAsset
from skillmotion_io.model.composition import Composition

USABLE = ("admitted", "repaired")  # the statuses `skillmotion run LIB` executes (quarantined and pending: not)


@dataclass(frozen=True)
class TrackerEvidence(JsonRecord, coerce=False):
    """A tracker's latest physical-trackability result on the asset (the one the gate decided by)."""

    tracker: str
    result: str  # pass | warn | fail
    mean_error: float | None = field(metadata=codec(key="mean"))  # mean joint tracking error (rad)
    peak_error: float | None = field(metadata=codec(key="peak"))
    # the latest frame from which leaving into standing survived
    latest_exit: int | None = field(metadata=codec(key="exit"))
    fall_time: float | None = field(metadata=codec(key="fall"))


def tracker_evidence(asset: SkillAsset) -> list[TrackerEvidence]:
    """One entry per tracker that executed the asset, its latest evidence (a ``skip`` is none)."""
    latest = {}
    for e in asset.execution.admission.evidence:
        if e.check == TRACKABILITY_CHECK and e.result in RAN:
            latest[evidence_tracker(e)] = e
    out = []
    for tracker, e in sorted(latest.items()):
        m = e.measured
        out.append(TrackerEvidence(tracker=tracker, result=e.result, mean_error=_num(m.get("mean_joint_error")),
                                   peak_error=_num(m.get("peak_joint_error")),
                                   latest_exit=_int(m.get("latest_feasible_exit_frame")),
                                   fall_time=_num(m.get("fall_time"))))
    return out


def _num(x: Any) -> float | None:
    return None if x is None else round(float(x), 4)


def _int(x: Any) -> int | None:
    return None if x is None else int(x)


def status_detail(asset: SkillAsset) -> tuple[list[str], str]:
    """The codes the gate recorded and its reasons in one line (empty for a clean admission)."""
    adm = asset.execution.admission
    codes = sorted({c for e in adm.evidence for c in e.codes})
    return codes, "; ".join(adm.reasons)


def composition_table(comp: Composition) -> dict[str, Any]:
    """The segment table and the boundary decisions of a composed asset, as the card shows them.

    A boundary's risk is the execution-evidence penalty the composer added to its mismatch d
    when ranking candidates (score - d); None where the composition was not evidence-ranked.
    """
    segments = [{"name": s.name, "kind": s.kind, "start": s.start_frame, "end": s.end_frame,
                 "asset": s.asset_id, "tracker": s.tracker} for s in comp.segments]
    boundaries = [{"from": b.from_asset, "to": b.to_asset, "decision": b.decision, "d": round(float(b.d), 4),
                   "risk": None if b.score is None else round(float(b.score) - float(b.d), 4),
                   "exit": b.exit_frame, "entry": b.entry_frame, "warnings": list(b.warnings)}
                  for b in comp.boundaries]
    return {"method": comp.method, "plan": list(comp.plan), "segments": segments, "boundaries": boundaries}


def card_record(asset: SkillAsset) -> dict[str, Any]:
    """The card's fields (JSON-ready, short keys: the page holds thousands of them)."""
    sem, prov, traj = asset.semantic, asset.semantic.provenance, asset.trajectory
    codes, reasons = status_detail(asset)
    record: dict[str, Any] = {
        "id": asset.id, "label": sem.label, "aliases": list(sem.aliases),
        "dataset": prov.dataset or "", "licence": prov.licence or "", "source": prov.source_kind,
        "duration": round(traj.duration_s, 3), "fps": traj.fps, "frames": traj.num_frames,
        "status": asset.execution.admission.status, "codes": codes, "reasons": reasons,
        "trackers": [t.to_dict() for t in tracker_evidence(asset)],
    }
    if prov.composition is not None:
        record["composition"] = composition_table(prov.composition)
    return record
