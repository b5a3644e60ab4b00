"""The long-horizon task manifest: prompt-conditioned plans drawn once, committed, reused.

130 tasks (20 two-action, 26 three-action, 36 five-action, 48 eight-action: 552 planned
boundaries) drawn with seed 20260726 from the labels the admitted library serves. Plans
are fixed before execution; every later run reads the committed manifest.
"""

from __future__ import annotations

import json
import random
from pathlib import Path

SEED = 20260726
COUNTS = {2: 20, 3: 26, 5: 36, 8: 48}
MANIFEST = Path(__file__).resolve().parent / "long_horizon_manifest.json"
EXCLUDED = ("stand", "composed")  # the bridge asset and composed references are not skills to ask for
CONNECTIVES = (", then ", ", then ", ", after that ", " and then ", ", followed by ")


def prompt_for(plan: list[str], rng: random.Random) -> str:
    words = [plan[0]]
    for label in plan[1:]:
        words.append(rng.choice(CONNECTIVES) + label)
    return "".join(words)


def generate(labels: list[str], *, seed: int | str = SEED, counts: dict[int, int] = COUNTS,
             prefix: str = "lh") -> list[dict]:
    """Tasks with no label repeated back to back (a switch must change skill)."""
    rng = random.Random(seed)
    pool = sorted(set(labels) - set(EXCLUDED))
    if len(pool) < 2:
        raise ValueError("the library serves fewer than two skill labels")
    tasks = []
    for length, count in counts.items():
        for i in range(count):
            plan = [rng.choice(pool)]
            while len(plan) < length:
                nxt = rng.choice(pool)
                if nxt != plan[-1]:
                    plan.append(nxt)
            tasks.append({"id": f"{prefix}-{length}-{i:03d}", "prompt": prompt_for(plan, rng), "plan": plan})
    return tasks


def extended(labels: list[str], n: int, lengths: list[int] | None = None) -> list[dict]:
    """``n`` further seeded tasks per length (``ext-L-iii``), for comparisons between methods.

    The manifest's lengths are drawn together with the next seed, as they always were, so a length
    asked for alone gets the same tasks; any other length (16, 32: plans longer than the paper's)
    is drawn with its own seed, so adding a length never changes another's tasks.
    """
    wanted = sorted(lengths) if lengths else sorted(COUNTS)
    standard = [t for t in generate(labels, seed=SEED + 1, counts={k: n for k in COUNTS}, prefix="ext")
                if len(t["plan"]) in wanted]
    longer = [t for L in wanted if L not in COUNTS
              for t in generate(labels, seed=f"{SEED + 1}:{L}", counts={L: n}, prefix="ext")]
    return standard + longer


def write_manifest(tasks: list[dict], path: Path = MANIFEST, **info: object) -> Path:
    doc = {"version": 1, "seed": SEED, "counts": {str(k): v for k, v in COUNTS.items()}, **info, "tasks": tasks}
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return path


def load_manifest(path: Path = MANIFEST) -> list[dict]:
    return json.loads(path.read_text())["tasks"]
