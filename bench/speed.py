"""``skillmotion bench speed``: the runner's, the composer's and the gate's speed as one JSON object.

    {"runner": {"bare_us_per_step", "rtf_ratio_logging", "logging_overhead",
                "batch_throughput_ratio_1core", "batch_throughput_ratio_2cores", "details"},
     "compose": {"ms_8_skills_500_assets_incl_load", "ms_8_skills_3000_assets_incl_load", "sizes",
                 "at_scale": {N: {"compose_ms", "open_ms", "add_1_ms", "peak_rss_mib", ...}}},
     "gate": {"assets", "s", "speedup_vs_sequential", "same_evidence"}}

runner (``bench/bench_runner.py`` measures): the core loop's microseconds per control step on
the TWIST2 walk, on one core; the runner with MCAP + Rerun logging against it (RTF ratio) and
against itself without logging (overhead); a batch of 16 walks (``skillmotion_runner.batch``) in simulated
seconds per CPU second on one core, and per wall second on two cores (two physics threads or two
processes of 8, whichever is faster), each over
the core loop's simulated seconds per CPU second on one core (targets 1.5 and 2.5). Best of
``--repeats``. compose: ``bench/bench_compose.py``'s measurement at 500 and 3,000 assets, with the
figures ``skillmotion bench scale`` recorded at every size (``at_scale``, read from
``bench/results/scale.json``, each with the time it was measured). gate: the TWIST2 trackability
check over the pieces of ``--gate-files`` clips drawn (seeded) from the motion data and
segmented into 3-8 s pieces, one batch (``check_many``) against one asset at a time.
Figures vary with the machine's load: they are measurements, not assertions.
"""

from __future__ import annotations

import argparse
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skillmotion_bench import bench_runner as br
from skillmotion_bench.speed_options import PARTS
from skillmotion_io.core.records import JsonRecord

GATE_SEGMENT_S = (3.0, 8.0)
GATE_SEED = 7
QUICK_SECONDS = 4.0  # --quick: the walk's first 4 s, one repeat


@dataclass(frozen=True)
class RunnerSpeed(JsonRecord, coerce=False):
    bare_us_per_step: float
    rtf_ratio_logging: float
    logging_overhead: float
    batch_throughput_ratio_1core: float
    batch_throughput_ratio_2cores: float
    details: dict[str, Any]


@dataclass(frozen=True)
class GateSpeed(JsonRecord, coerce=False):
    assets: int
    s: float  # the batched check's wall time
    speedup_vs_sequential: float
    sequential_s: float
    same_evidence: bool  # the batch gave every asset the evidence it gets alone
    files: tuple[str, ...]


def measure_runner(*, motions: Path = br.DEFAULT_MOTIONS, clip: str = br.DEFAULT_CLIP, repeats: int = 3,
                   quick: bool = False) -> RunnerSpeed:
    import tempfile

    from skillmotion_runner.reference import Reference
    from skillmotion_runner.trackers import make_tracker

    walk, name = br.load_walk(motions, clip)
    reference = Reference(br.head(walk, QUICK_SECONDS) if quick else walk, name)
    tracker = make_tracker("twist2")
    work = Path(tempfile.mkdtemp(prefix="skm-bench-speed-"))
    try:
        with br.one_core() as core:
            br.bare_loop(reference, tracker)  # warm-up
            runs: dict[str, list[br.LoopTiming]] = {"bare": [], "off": [], "both": []}
            for _ in range(repeats):
                runs["bare"].append(br.bare_loop(reference, tracker))
                runs["off"].append(br.runner_once(reference, tracker, "off", work))
                runs["both"].append(br.runner_once(reference, tracker, "both", work))
            one = [br.batch_loop(reference, tracker, br.BATCH, threads=1) for _ in range(repeats)]
        two = [br.batch_loop(reference, tracker, br.BATCH, threads=2) for _ in range(repeats)]
        procs = [br.batch_processes(motions, clip, QUICK_SECONDS if quick else None) for _ in range(repeats)]
        physics = br.physics_rates(reference, tracker)
    finally:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    bare, off, both = (min(runs[k], key=lambda r: r.wall_s) for k in ("bare", "off", "both"))
    bare_cpu = min(r.cpu_s for r in runs["bare"])
    bare_rate = bare.sim_s / bare_cpu  # simulated s per CPU s, one core
    b1 = max(one, key=lambda b: b.sim_per_cpu_s)
    b2t = max(two, key=lambda b: b.sim_per_wall_s)
    b2p = max(procs, key=lambda b: b.sim_per_wall_s)
    b2 = max(b2t, b2p, key=lambda b: b.sim_per_wall_s)  # the faster way to use two cores
    details = {"clip": name, "sim_s": reference.duration_s, "repeats": repeats, "core": core, "quick": quick,
               "bare": bare.to_dict(), "runner_off": off.to_dict(), "runner_both": both.to_dict(),
               "bare_sim_per_cpu_s": bare_rate, "batch_1core": b1.to_dict(), "batch_2threads": b2t.to_dict(),
               "batch_2processes": b2p.to_dict(), "two_cores_by": "processes" if b2 is b2p else "threads",
               "physics_us_per_model_step": physics.to_dict(),
               "rtf_ratio_logging_cpu": bare_cpu / min(r.cpu_s for r in runs["both"])}
    return RunnerSpeed(bare_us_per_step=bare.us_per_step, rtf_ratio_logging=both.rtf / bare.rtf,
                       logging_overhead=both.wall_s / off.wall_s - 1,
                       batch_throughput_ratio_1core=b1.sim_per_cpu_s / bare_rate,
                       batch_throughput_ratio_2cores=b2.sim_per_wall_s / bare_rate, details=details)


def gate_sample(motions: Path, n_files: int, seed: int = GATE_SEED) -> list[Any]:
    """Seeded sample of ``n_files`` motion files (any dataset); those that convert."""
    from skillmotion_io.ingest.convert_job import expand_sources

    files, _ = expand_sources([str(motions)])
    files = sorted(files, key=lambda f: str(f.path))
    return random.Random(seed).sample(files, min(n_files, len(files)))


def measure_gate(*, motions: Path = br.DEFAULT_MOTIONS, n_files: int = 3, tracker: str = "twist2") -> GateSpeed:
    from skillmotion_io.ingest.convert_job import convert_files
    from skillmotion_runner.trackability import ExitCheckConfig, ExitTrackabilityCheck

    files = gate_sample(motions, n_files)
    results = convert_files(files, segment_range=GATE_SEGMENT_S)
    pieces = [a for r in results for a in r.assets if a.status != "quarantined"]
    check = ExitTrackabilityCheck(ExitCheckConfig(tracker=tracker))
    if pieces:
        check(pieces[0])  # warm-up: the policy session, the scene
    t = time.perf_counter()
    alone = [check(a) for a in pieces]
    sequential = time.perf_counter() - t
    t = time.perf_counter()
    together = check.check_many(pieces)
    batched = time.perf_counter() - t

    def facts(r: Any) -> tuple[Any, ...]:
        return r.evidence.result, r.evidence.measured, r.exit_feasibility

    return GateSpeed(assets=len(pieces), s=batched, speedup_vs_sequential=sequential / batched if batched else 0.0,
                     sequential_s=sequential, same_evidence=[facts(r) for r in alone] == [facts(r) for r in together],
                     files=tuple(str(f.path.relative_to(motions)) for f in files))


def measure_compose(*, motions: Path, quick: bool) -> dict[str, Any]:
    """The 8-skill composition from disk at 500 and 3,000 assets, measured now (``bench_compose``: the two
    figures of record, then each size's parts), and the figures ``bench scale`` recorded at every size it ran
    (``bench/results/scale.json``: not measured by this run, which says when they were)."""
    from skillmotion_bench.bench_compose import SIZES
    from skillmotion_bench.bench_compose import measure_compose as compose_timing

    timing = compose_timing(SIZES, motions=motions, repeats=1 if quick else 5)
    return {**timing.to_dict(), "at_scale": recorded_scale()}


SCALE_FIGURES = ("compose_ms", "compose_cpu_ms", "compose_again_ms", "open_ms", "ls_select_ms", "add_1_ms",
                 "add_1_cpu_ms", "add_1000_ms", "peak_rss_mib", "index_bytes", "build_s", "measured", "targets")


SCALE_JSON = Path(__file__).resolve().parent / "results" / "scale.json"


def recorded_scale(path: Path = SCALE_JSON) -> dict[str, Any]:
    """Per library size, what ``skillmotion bench scale --assets N`` last recorded (empty when it never ran)."""
    import json

    if not path.is_file():
        return {}
    sizes = json.loads(path.read_text()).get("sizes", {})
    return {n: {k: r[k] for k in SCALE_FIGURES if k in r} for n, r in sizes.items()}


def skipped(part: str) -> dict[str, Any]:
    keys = {"runner": ("bare_us_per_step", "rtf_ratio_logging", "logging_overhead", "batch_throughput_ratio_1core",
                       "batch_throughput_ratio_2cores"),
            "compose": ("ms_8_skills_500_assets_incl_load", "ms_8_skills_3000_assets_incl_load"),
            "gate": ("assets", "s", "speedup_vs_sequential")}[part]
    return {**dict.fromkeys(keys), "missing": "not measured in this run (--parts)"}


def run(args: argparse.Namespace) -> dict[str, Any]:
    """The speed object (what ``--json`` prints); parts left out are null with a note."""
    from skillmotion_io.core.errors import UsageError

    parts = [x.strip() for x in str(args.parts).split(",") if x.strip()]
    bad = [x for x in parts if x not in PARTS]
    if bad:
        raise UsageError(f"unknown speed part {bad[0]!r}; parts: {', '.join(PARTS)}", field="parts")
    motions = Path(args.motions)
    repeats = 1 if args.quick else max(1, args.repeats)
    out: dict[str, Any] = {}
    out["runner"] = measure_runner(motions=motions, repeats=repeats, quick=args.quick).to_dict() \
        if "runner" in parts else skipped("runner")
    out["compose"] = measure_compose(motions=motions, quick=args.quick) if "compose" in parts else skipped("compose")
    out["gate"] = measure_gate(motions=motions, n_files=1 if args.quick else args.gate_files).to_dict() \
        if "gate" in parts else skipped("gate")
    return out


def summary(speed: dict[str, Any]) -> str:
    """The speed object as text."""
    lines = ["skillmotion bench speed"]
    for part, values in speed.items():
        lines.append(f"  {part}:")
        for k, v in values.items():
            if not isinstance(v, (dict, list)):
                lines.append(f"    {k:<36} {v:.3f}" if isinstance(v, float) else f"    {k:<36} {v}")
        for n, r in values.get("at_scale", {}).items():
            lines.append(f"    at {int(n):,} assets (recorded {r.get('measured', '?')[:10]}): compose 8 skills "
                         f"{r.get('compose_ms')} ms, open {r.get('open_ms')} ms, add 1 {r.get('add_1_ms')} ms")
    return "\n".join(lines)


__all__ = ["GateSpeed", "RunnerSpeed", "measure_compose", "measure_gate", "measure_runner", "recorded_scale",
           "run", "summary"]
