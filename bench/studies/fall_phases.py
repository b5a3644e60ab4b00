"""Where episodes fall, per method, and how a library's robustness evidence predicts it.

    python bench/studies/fall_phases.py --records bench/out/long_horizon_sim2real_x3_holosoma_wbt_ppo/records.jsonl \
        --library bench/out/library_robust.skm-lib --tracker holosoma-wbt-ppo --conditions sim2real

From a ``bench long-horizon`` records file it counts, per row (variant) and tracker, the episodes that fell
in the first skill (before the first boundary's transition started), within ``--window`` seconds after a
transition started, and later. Transitions move falls in time rather than prevent them where the falls
come from the skills themselves; this tells the two apart. With ``--library`` it also reads each executed
asset's robustness evidence for ``--tracker`` under ``--conditions`` (SPEC.md section 7.2) and prints,
per survival share, how often the robot fell in the first skill (one asset, entered at its first frame,
as the robustness check executes it), and which share of executed skills came from each survival share.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

STAND = "skillmotion/stand"


def phases(records: list[dict[str, Any]], window: float) -> dict[tuple[str, str], Counter]:
    """Per (variant, tracker): episodes, successes and falls by phase (first skill, near an entry, later)."""
    out: dict[tuple[str, str], Counter] = defaultdict(Counter)
    for r in records:
        c = out[(r.get("variant", r["method"]), r.get("tracker", "twist2"))]
        c["episodes"] += 1
        c["successes"] += bool(r["success"])
        if not r.get("fell") or r.get("fall_time") is None:
            continue
        starts = [b["start_s"] for b in r["boundaries"] if b.get("start_s") is not None]
        t = r["fall_time"]
        if not starts or t < starts[0]:
            c["fell in the first skill"] += 1
        elif any(s <= t <= s + window for s in starts):
            c[f"fell within {window:g} s of a transition's start"] += 1
        else:
            c["fell later"] += 1
    return out


def survival_of(library: str, tracker: str, conditions: str) -> dict[str, float | None]:
    """Each asset's share of draws ``tracker`` got through under ``conditions`` (None: no evidence)."""
    from skillmotion_io.ingest.robustness import survival
    from skillmotion_io.library.store import Library
    from skillmotion_io.model import Admission

    with Library(library) as lib:
        return {aid: survival(Admission.from_dict(e.metadata["execution"]["admission"]).evidence, tracker, conditions)
                for aid, e in lib.entries.items()}


def by_survival(records: list[dict[str, Any]], survival: dict[str, float | None], tracker: str
                ) -> tuple[dict[str, Counter], dict[float | None, list[int]]]:
    """Per variant, the executed skills by their asset's survival; and over every row, first skills and
    first-skill falls by survival."""
    used: dict[str, Counter] = defaultdict(Counter)
    first: dict[float | None, list[int]] = defaultdict(lambda: [0, 0])
    for r in records:
        if r.get("tracker", "twist2") != tracker:
            continue
        ids = [a for a in r.get("assets", {}) if a != STAND]
        for a in ids:
            used[r.get("variant", r["method"])][survival.get(a)] += 1
        if not ids:
            continue
        starts = [b["start_s"] for b in r["boundaries"] if b.get("start_s") is not None]
        fell_first = bool(r.get("fell")) and r.get("fall_time") is not None and (not starts or r["fall_time"] < starts[0])
        cell = first[survival.get(ids[0])]
        cell[0] += 1
        cell[1] += fell_first
    return used, first


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--records", type=Path, required=True, help="a bench long-horizon records.jsonl")
    p.add_argument("--window", type=float, default=2.5, help="seconds after a transition's start (default 2.5)")
    p.add_argument("--library", help="a library with robustness evidence, for the survival tables")
    p.add_argument("--tracker", default="twist2")
    p.add_argument("--conditions", default="sim2real")
    args = p.parse_args(argv)
    records = [json.loads(line) for line in args.records.read_text().splitlines() if line.strip()]
    for (variant, tracker), c in sorted(phases(records, args.window).items()):
        falls = ", ".join(f"{k} {v}" for k, v in c.items() if k.startswith("fell"))
        print(f"{variant:<16} {tracker:<17} {c['successes']}/{c['episodes']} succeeded; {falls}")
    if args.library:
        used, first = by_survival(records, survival_of(args.library, args.tracker, args.conditions), args.tracker)
        key = lambda v: (v is None, v or 0.0)  # noqa: E731
        print(f"\nfirst skills by the asset's share of {args.conditions} draws {args.tracker} got through "
              "(skills, falls in them):")
        for s in sorted(first, key=key):
            print(f"  {s if s is not None else 'no evidence'}: {first[s][0]}, {first[s][1]}")
        print("\nexecuted skills by that share, per row:")
        for variant, c in sorted(used.items()):
            print(f"  {variant:<16} " + ", ".join(f"{s if s is not None else 'none'}: {c[s]}" for s in sorted(c, key=key)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
