"""The benchmark's v2 aggregates: repeated trials, hazard-predicted success, progress, safety.

Nominal execution saturates the long-horizon benchmark (every method completes nearly every
task), so the v2 protocol perturbs execution (``skillmotion_runner.perturb``) and repeats each (task,
method) K times. What it adds to the summary, per method:

* per-task success fractions over the K seeds, compared between methods on the same tasks by a
  sign test and the exact Wilcoxon signed-rank test (pooled rates keep their Wilson intervals);
* the per-boundary hazard h (attempted boundaries the robot did not get through) and the
  sequence success it predicts at each plan length, (1 - h)^(L - 1), beside the measured one:
  where the two agree, failures are boundary failures that compound independently; and with the
  in-skill hazard h_s (attempted skills it fell in past their entry), (1 - h)^(L - 1) (1 - h_s)^L;
* progress: the fraction of a plan's skills completed, per episode, averaged;
* hardware safety at the boundaries (``skillmotion_runner.safety``): peak joint speed against its limit,
  time at torque saturation, peak torque, foot slip, over each attempted boundary's window.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

from skillmotion_bench.stats import paired_fractions, rate

SAFETY_KEYS = ("peak_speed_frac", "saturation_s", "peak_torque", "foot_slip")


def task_fractions(records: list[dict]) -> dict[str, float]:
    """Per task: the fraction of its episodes (seeds) that succeeded."""
    ok: dict[str, list[bool]] = defaultdict(list)
    for r in records:
        ok[r["task_id"]].append(bool(r["success"]))
    return {t: sum(v) / len(v) for t, v in ok.items()}


def paired(by_variant: dict[str, list[dict]], variants: list[str], ref_variant: str) -> dict[str, dict]:
    """Each other method against ``ref_variant`` on per-task success fractions."""
    ref = task_fractions(by_variant.get(ref_variant, []))
    return {v: {"against": ref_variant, **paired_fractions(ref, task_fractions(by_variant.get(v, [])))}
            for v in variants if v != ref_variant}


def skill_hazard(recs: list[dict]) -> dict:
    """Attempted skills the robot failed in with no boundary to blame (it fell inside the skill, past
    the entry window), over the skills attempted; composition failures are left out."""
    attempts = failures = 0
    for r in recs:
        if r.get("error") or r.get("progress") is None:
            continue
        at_boundary = any(b["reached"] and not b["success"] for b in r["boundaries"])
        inside = not r["success"] and not at_boundary
        attempts += round(r["progress"] * len(r["plan"])) + inside
        failures += inside
    return rate(failures, attempts)


def hazard_prediction(recs: list[dict]) -> dict[str, Any]:
    """The pooled per-boundary hazard and, per plan length, the success it predicts beside the measured
    (and the success predicted with the in-skill hazard too)."""
    attempted = [b for r in recs for b in r["boundaries"] if b["reached"]]
    failed = sum(not b["success"] for b in attempted)
    h, hs = rate(failed, len(attempted)), skill_hazard(recs)
    by_length = {}
    for L in sorted({len(r["plan"]) for r in recs}):
        mine = [r for r in recs if len(r["plan"]) == L]
        predicted = None if h["rate"] is None else (1 - h["rate"]) ** (L - 1)
        band = [(1 - h["ci95"][1]) ** (L - 1), (1 - h["ci95"][0]) ** (L - 1)]
        both = None if predicted is None or hs["rate"] is None else predicted * (1 - hs["rate"]) ** L
        by_length[str(L)] = {"measured": rate(sum(r["success"] for r in mine), len(mine)), "predicted": predicted,
                             "predicted_ci95": band, "predicted_with_skills": both}
    return {"boundary_failure": h, "skill_failure": hs, "by_length": by_length}


def progress(recs: list[dict]) -> float | None:
    """The mean fraction of planned skills completed per episode."""
    vals = [r["progress"] for r in recs if r.get("progress") is not None]
    return sum(vals) / len(vals) if vals else None


def boundary_safety(recs: list[dict]) -> dict[str, Any]:
    """Over attempted boundaries with a measured window: mean and maximum of each safety measure."""
    rows = [b["safety"] for r in recs for b in r["boundaries"] if b["reached"] and b.get("safety")]
    out: dict[str, Any] = {"boundaries": len(rows)}
    for k in SAFETY_KEYS:
        vals = [s[k] for s in rows if s.get(k) is not None]
        out[k] = {"mean": sum(vals) / len(vals), "max": max(vals)} if vals else None
    out["saturated_boundaries"] = rate(sum(s["saturation_s"] > 0 for s in rows), len(rows))
    return out


def extend(table: dict[str, dict], by_variant: dict[str, list[dict]]) -> None:
    """Add the v2 columns to ``summarise``'s per-method rows."""
    for v, row in table.items():
        recs = by_variant.get(v, [])
        row["progress"] = progress(recs)
        row["hazard_prediction"] = hazard_prediction(recs)
        row["safety"] = boundary_safety(recs)
        row["seeds"] = sorted({r.get("seed", 0) for r in recs})
