"""Every recorded boundary of a ``bench long-horizon`` run, with when it was executed and what followed it.

    python -m skillmotion_bench.boundary_rows --records bench/out/long_horizon_fixed_sim2real/records.jsonl \
        --out boundaries.jsonl --workers 2

A run's records say per boundary which transition was chosen and whether the robot fell *at* it (inside
the transition or the first control steps after); they do not say when the transition ran, so a fall a
second later counts as the next skill's. This study composes each recorded episode again exactly as the
benchmark did (same plan, fixed assets, composer settings; the composed checksum must match the record)
and writes one row per planned boundary: the transition kind and length, d and its terms, where the
splice cut the two clips, the reference's joint and root speed on both sides, the transition's start and
end in episode time, and the outcome over windows after it (no fall before ``enter + W`` for W = 1, 2 s;
the next skill completed). Those rows are the training records of the transition-feasibility model
(``skillmotion_composer.feasibility``; ``python -m skillmotion_bench.feasibility_fit`` fits it).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from functools import partial
from pathlib import Path
from typing import Any

from tqdm import tqdm

from skillmotion_composer.feasibility import PairState
from skillmotion_io.executor import make_executor, map_unordered

WINDOWS_S = (1.0, 2.0)


def _next_completed(record: dict[str, Any], b: int) -> bool:
    """Whether the skill after boundary ``b`` was completed: the next boundary reached (or, after the last
    boundary, the episode a success)."""
    bounds = record["boundaries"]
    if not bounds[b].get("reached"):
        return False
    return bool(bounds[b + 1].get("reached")) if b + 1 < len(bounds) else bool(record["success"])


def rows_of(record: dict[str, Any], library: str) -> list[dict[str, Any]]:
    """The boundary rows of one episode record (an executor's job); [] where it cannot be recomposed."""
    from skillmotion_bench import long_horizon as lh

    job = lh.EpisodeJob(task_id=record["task_id"], plan=tuple(record["plan"]), method=record["method"],
                        variant=record["variant"], library=library, tracker=record.get("tracker", "twist2"),
                        seed=record["seed"], assets=tuple(record["fixed_assets"]) if record.get("fixed_assets") else None,
                        perturb=record.get("perturb", "nominal"), joint_noise_rad=record.get("joint_noise_rad", 0.0))
    c = lh._compose(job)
    if c.composed is None:
        return []
    asset = c.composed.asset
    fps = float(asset.trajectory.fps)
    comp = asset.semantic.provenance.composition
    skills = [i for i, s in enumerate(comp.segments) if s.kind == "skill"]
    fall = record.get("fall_time")
    clips = {clip.id: clip for label in dict.fromkeys(record["plan"]) for clip in c.source.clips_for(label)}
    out = []
    for b, cb in enumerate(comp.boundaries):
        if b + 1 >= len(skills):
            break
        p, s = comp.segments[skills[b]], comp.segments[skills[b + 1]]
        start, enter = p.end_frame / fps, s.start_frame / fps
        prev, succ = clips[cb.from_asset], clips[cb.to_asset]
        exit_cut = (len(prev.q) - 1 - cb.exit_frame) / fps
        entry_skip = cb.entry_frame / fps
        pair = PairState.of(prev.qd[cb.exit_frame], prev.vel[cb.exit_frame], succ.qd[cb.entry_frame],
                            succ.vel[cb.entry_frame])
        rec_b = record["boundaries"][b] if b < len(record["boundaries"]) else {}
        reached = bool(rec_b.get("reached"))
        row = {"key": record["key"], "task_id": record["task_id"], "variant": record["variant"],
               "method": record["method"], "tracker": job.tracker, "perturb": job.perturb, "seed": job.seed,
               "index": b, "decision": cb.decision, "d": cb.d, "terms": dict(cb.terms), "seam_s": cb.seam_s,
               "half_life_s": cb.half_life_s, "risk": cb.risk, "transition_s": enter - start,
               "exit_cut_s": exit_cut, "entry_skip_s": entry_skip, **asdict(pair),
               "start_s": start, "enter_s": enter, "reached": reached,
               "fall_attributed": bool(rec_b.get("fall_attributed")),
               "next_completed": _next_completed(record, b),
               "composed_matches": asset.trajectory.content_sha256() == record.get("composed_sha256")}
        for w in WINDOWS_S:
            row[f"survived_{w:g}s"] = reached and not (fall is not None and start <= fall < enter + w)
        out.append(row)
    return out


def extract(paths: list[Path], library: str, workers: int | None = None) -> list[dict[str, Any]]:
    """The boundary rows of every episode in the records files ``paths``, sorted by record key and index."""
    records = [json.loads(line) for path in paths for line in path.read_text().splitlines() if line.strip()]
    records = [r for r in records if not r.get("error")]
    with tqdm(total=len(records), desc="episodes", unit="episode", file=sys.stderr) as bar, \
            make_executor(workers) as executor:
        results = map_unordered(partial(rows_of, library=library), records, executor, on_done=lambda _: bar.update())
    return sorted((r for rs in results for r in rs), key=lambda r: (r["key"], r["index"]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m skillmotion_bench.boundary_rows", description=__doc__.split("\n\n")[0])
    ap.add_argument("--records", type=Path, required=True, action="append", help="a bench long-horizon records.jsonl")
    ap.add_argument("--library", default="bench/out/library.skm-lib", help="the library the run composed from")
    ap.add_argument("--out", type=Path, required=True, help="where the boundary rows go (JSON lines)")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: the shared executor's)")
    args = ap.parse_args(argv)
    for path in args.records:
        if not path.is_file():
            ap.error(f"--records {path}: no such file")
    rows = extract(args.records, args.library, args.workers)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))
    matched = sum(r["composed_matches"] for r in rows)
    print(f"{len(rows)} boundaries -> {args.out} ({matched} from compositions matching the recorded checksum)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
