"""Which bounds a composed reference breaks, recorded without refusing it.

For the ablation's "without bridge validation" variant: the composer builds its seams and
bridges without checking them and the composed asset is executed even when invalid. Each
episode records what validation would have found: the asset validator's error codes, and,
per transition segment (seam, bridge, blend), the composer's own relative checks
(``skillmotion_composer.validation.check_frames``: joint limit, velocity limit, acceleration beyond what
the segment's endpoints already reach).
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

TRANSITIONS = ("seam", "bridge", "blend")


def broken_bounds(composed: Any, config: Any, embodiment: str) -> dict[str, Any]:
    """``{"asset_codes": [...], "transitions": [{"segment", "kind", "bounds": [...]}], "broken": [...]}``."""
    from skillmotion_composer.validation import JointBounds, check_frames
    from skillmotion_io.embodiment_profiles import get_profile

    asset = composed.asset
    traj = asset.trajectory
    q = np.asarray(traj.joint_pos, dtype=float)
    qd = np.asarray(traj.joint_vel, dtype=float)
    qdd = np.gradient(qd, axis=0) * traj.fps if len(qd) > 1 else np.zeros_like(qd)
    bounds = JointBounds.of(get_profile(embodiment), tuple(traj.joint_names))
    transitions = []
    for i, seg in enumerate(asset.semantic.provenance.composition.segments):
        if seg.kind not in TRANSITIONS:
            continue
        a, b = max(seg.start_frame - 1, 0), min(seg.end_frame, len(q) - 1)  # the kept endpoint frames around it
        if b <= a:
            continue
        res = check_frames(q[a:b + 1], traj.fps, bounds, config.bounds, qd[[a, b]], qdd[[a, b]])
        if not res.ok:
            transitions.append({"segment": i, "kind": seg.kind,
                                "bounds": sorted({p.split(":")[0] for p in res.problems}),
                                "excess": round(res.excess, 4)})
    codes = sorted({f.code for f in composed.findings})
    broken = sorted({b for t in transitions for b in t["bounds"]} | {f"asset {c}" for c in codes})
    return {"asset_codes": codes, "transitions": transitions, "broken": broken}


def summarise(records: list[dict]) -> dict[str, dict[str, Any]]:
    """Per variant with recorded checks: references checked, references breaking any bound, and per bound."""
    out: dict[str, dict[str, Any]] = {}
    for r in records:
        bb = r.get("broken_bounds")
        if bb is None:
            continue
        row = out.setdefault(r["variant"], {"checked": 0, "broken": 0, "by_bound": Counter(),
                                            "transitions_broken": 0})
        row["checked"] += 1
        row["broken"] += bool(bb["broken"])
        row["by_bound"].update(bb["broken"])
        row["transitions_broken"] += len(bb["transitions"])
    return {v: {**row, "by_bound": dict(sorted(row["by_bound"].items()))} for v, row in out.items()}


def cells(summary: dict[str, dict[str, Any]]) -> dict[str, str]:
    """One report cell per variant: how many references broke a bound, and which."""
    out = {}
    for v, row in summary.items():
        which = ", ".join(f"{b} {n}" for b, n in row["by_bound"].items())
        out[v] = f"{row['broken']}/{row['checked']} references" + (f" ({which})" if which else "")
    return out
