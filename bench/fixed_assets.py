"""The fixed-asset protocol (``skillmotion bench long-horizon --assets fixed``).

The default protocol lets each method pick its assets: the baselines take each label's first
asset by id, CHOREO searches them all, so a difference between methods mixes asset choice
with transition quality. Here each task's assets are drawn once, seeded per task, from the
admitted assets serving each label, and recorded beside the plan in a version-2 manifest;
every method composes exactly those assets (``compose_labels(fixed_assets=...)``), and CHOREO
still chooses its exits and entries within them. A label that occurs at several steps of a
task uses the one asset drawn for it (``assets`` lists it at each of its steps).
"""

from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Any

from skillmotion_bench.tasks import SEED

MANIFEST_V2 = Path(__file__).resolve().parent / "long_horizon_manifest_v2.json"


def draw(tasks: list[dict], served: dict[str, list[str]], *, seed: int = SEED) -> list[dict]:
    """Each task with ``assets``: one asset id per plan step, drawn by ``random.Random(seed:task id)``."""
    out = []
    for t in tasks:
        rng = random.Random(f"{seed}:{t['id']}")
        chosen: dict[str, str] = {}
        for label in t["plan"]:
            if label not in chosen:
                chosen[label] = rng.choice(sorted(served[label]))
        out.append({**t, "assets": [chosen[label] for label in t["plan"]]})
    return out


def served_ids(library: str) -> dict[str, list[str]]:
    from skillmotion_bench.long_horizon import _source

    return {label: sorted(c.id for c in clips) for label, clips in _source(library).clips.items()}


def attach(tasks: list[dict], library: str, path: Path, *, seed: int = SEED) -> list[dict]:
    """The tasks with their fixed assets: read from the v2 manifest at ``path`` when it has them all,
    else drawn and written there (the v1 plan kept, ``assets`` beside it)."""
    have = {}
    if path.exists():
        have = {t["id"]: t for t in json.loads(path.read_text())["tasks"]}
    if all(t["id"] in have and have[t["id"]]["plan"] == t["plan"] for t in tasks):
        return [have[t["id"]] for t in tasks]
    drawn = draw(tasks, served_ids(library), seed=seed)
    merged = {**have, **{t["id"]: t for t in drawn}}
    doc = {"version": 2, "seed": seed, "assets": "one admitted asset per label per task, drawn with "
           "random.Random(f'{seed}:{task id}') from the label's assets sorted by id", "tasks": list(merged.values())}
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return drawn


def beside_default(summary: dict[str, Any], default_json: Path) -> str:
    """A markdown table: each method's success under the fixed-asset protocol beside the default's."""
    if not default_json.exists():
        return ""
    default = json.loads(default_json.read_text())["summary"]["table"]
    lines = ["Beside the default protocol (each method chooses its assets; "
             f"`{default_json.name}`):", "", "| method | SR default | SR fixed assets | switch SR default | "
             "switch SR fixed | falls default | falls fixed |", "|---|---|---|---|---|---|---|"]
    for name, row in summary["table"].items():
        d = default.get(name)
        if d is None:
            continue

        def cell(r: dict) -> str:
            return "-" if r.get("rate") is None else f"{100 * r['rate']:.1f} % ({r['k']}/{r['n']})"

        lines.append(f"| {name} | {cell(d['sr'])} | {cell(row['sr'])} | {cell(d['switch_sr'])} | "
                     f"{cell(row['switch_sr'])} | {d['fall_rate']['k']} | {row['fall_rate']['k']} |")
    return "\n".join(lines) + "\n"
