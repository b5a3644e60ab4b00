"""The runner benchmark's detailed report: throughput per logging configuration, profile, memory.

    taskset -c 1 python bench/bench_runner.py [--repeats 7] [--json] [--no-memory] [--no-profile]

Measurements are ``bench/bench_runner.py``'s; this module runs them and reports. Every
configuration (core loop; runner with no logging, MCAP, Rerun, both) is run ``--repeats``
times, interleaved (the order rotated each repeat), after one untimed warm-up each; the best
run counts, and the median of back-to-back ratios and the CPU-time ratios are printed beside
it, because a shared machine's speed drifts by tens of per cent from one second to the next.
Memory is measured in fresh child processes. Targets (read from the figures; the script always
exits 0): runner with logging >= 0.8x the core loop's RTF; logging overhead <= 15 %; memory
bounded (a 4x longer episode's peak about 1x the short one's).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from skillmotion_bench import bench_runner as br
from skillmotion_io.environment_stamp import stamp_dict

CONFIGS = ("off", "mcap", "rerun", "both")
LABELS = {"off": "runner, logging off", "mcap": "runner, MCAP only", "rerun": "runner, Rerun only",
          "both": "runner, MCAP + Rerun"}


def run_memory_child(which: str, args: argparse.Namespace) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "skillmotion_bench.bench_runner_report", "--memory-child", which,
           "--motions", str(args.motions), "--clip", args.clip]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        return {"which": which, "error": res.stderr.strip().splitlines()[-1] if res.stderr.strip() else "failed"}
    return dict(json.loads(res.stdout.strip().splitlines()[-1]))


def measure(args: argparse.Namespace) -> dict[str, Any]:
    """Every measurement of the report, as one JSON-ready dict."""
    from skillmotion_runner.reference import Reference
    from skillmotion_runner.trackers import make_tracker

    started = time.perf_counter()
    walk, name = br.load_walk(args.motions, args.clip)
    reference = Reference(walk, name)
    tracker = make_tracker("twist2")
    spec = tracker.spec
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    r: dict[str, Any] = {"clip": name, "reference_s": reference.duration_s, "frames": reference.num_frames,
                         "control_hz": 1 / spec.control_dt, "decimation": spec.decimation, "repeats": args.repeats,
                         "cpu": platform.processor() or platform.machine(), "python": platform.python_version(),
                         "mujoco": mujoco.__version__, "cpu_affinity": affinity}
    work = Path(tempfile.mkdtemp(prefix="skm-bench-runner-"))
    try:
        br.bare_loop(reference, tracker)
        for c in CONFIGS:
            br.runner_once(reference, tracker, c, work)
        names = ("bare", *CONFIGS)
        runs: dict[str, list[br.LoopTiming]] = {c: [] for c in names}
        for i in range(args.repeats):  # interleaved, rotated so that no configuration always follows another
            for c in names[i % len(names):] + names[:i % len(names)]:
                runs[c].append(br.bare_loop(reference, tracker) if c == "bare"
                               else br.runner_once(reference, tracker, c, work))
        for c in names:
            b = min(runs[c], key=lambda x: x.wall_s)
            r[c] = {**b.to_dict(), "best_cpu_s": min(x.cpu_s for x in runs[c]),
                    "all_wall_s": [x.wall_s for x in runs[c]], "all_success": all(x.success for x in runs[c])}
        bare = r["bare"]
        for c in CONFIGS:
            x = r[c]
            x["ratio_to_bare"] = x["rtf"] / bare["rtf"]
            x["ratio_to_bare_cpu"] = bare["best_cpu_s"] / x["best_cpu_s"]
            x["ratio_to_bare_paired_median"] = float(np.median([a.wall_s / y.wall_s
                                                                for a, y in zip(runs["bare"], runs[c])]))
            if c != "off":
                x["logging_overhead"] = x["wall_s"] / r["off"]["wall_s"] - 1
                x["logging_overhead_cpu"] = x["best_cpu_s"] / r["off"]["best_cpu_s"] - 1
                x["logging_overhead_paired_median"] = float(np.median([y.wall_s / o.wall_s - 1
                                                                       for y, o in zip(runs[c], runs["off"])]))
        if not args.no_profile:
            r["phases"] = min((br.bare_loop(reference, tracker, phases=True) for _ in range(max(1, min(3, args.repeats)))),
                              key=lambda x: x.wall_s).to_dict()
            r["profile"] = [br.profile_runner(reference, tracker, work, c).to_dict() for c in ("both", "off")]
        if not args.no_memory:
            r["memory"] = {w: run_memory_child(w, args) for w in ("short", "long")}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    r["bench_wall_s"] = time.perf_counter() - started
    r["verdicts"] = verdicts(r)
    return r


def verdicts(r: dict[str, Any]) -> list[dict[str, Any]]:
    both = r["both"]
    out = [("runner + logging RTF / core loop RTF", f"{both['ratio_to_bare']:.2f}x", f">= {br.RATIO_TARGET}",
            both["ratio_to_bare"] >= br.RATIO_TARGET,
            f"paired median {both['ratio_to_bare_paired_median']:.2f}x, CPU time {both['ratio_to_bare_cpu']:.2f}x"),
           ("logging overhead (MCAP + Rerun)", f"{both['logging_overhead'] * 100:+.1f} %",
            f"<= {br.OVERHEAD_TARGET * 100:.0f} %", both["logging_overhead"] <= br.OVERHEAD_TARGET,
            f"paired median {both['logging_overhead_paired_median'] * 100:+.1f} %, "
            f"CPU time {both['logging_overhead_cpu'] * 100:+.1f} %")]
    mem = r.get("memory")
    if mem and "error" not in mem["short"] and "error" not in mem["long"]:
        ratio = mem["long"]["tracemalloc_peak_bytes"] / max(mem["short"]["tracemalloc_peak_bytes"], 1)
        rss = mem["long"]["maxrss_after_bytes"] / max(mem["short"]["maxrss_after_bytes"], 1)
        out.append(("memory, 4x longer episode / short", f"{ratio:.2f}x", f"~1 (<= {br.MEMORY_RATIO_LIMIT})",
                    ratio <= br.MEMORY_RATIO_LIMIT, f"peak RSS {rss:.2f}x"))
    return [{"check": a, "value": v, "target": t, "pass": bool(p), "cross_check": x} for a, v, t, p, x in out]


def report(r: dict[str, Any]) -> str:
    mb = 2.0 ** 20
    lines = [f"skillmotion runner benchmark: {r['clip']} ({r['reference_s']:.2f} s, {r['frames']} frames), twist2 "
             f"{r['control_hz']:.0f} Hz x {r['decimation']} physics steps",
             f"  CPU affinity {r['cpu_affinity']}, {r['cpu']}, Python {r['python']}, MuJoCo {r['mujoco']}; best of "
             f"{r['repeats']} after a warm-up", "",
             "Throughput (RTF = simulated s / wall s; 'paired' = median of back-to-back ratios)",
             f"  {'configuration':<26} {'wall s':>6} {'RTF':>6} {'/core':>5} {'paired':>6} {'overhead':>8} "
             f"{'us/step':>7} {'CPU s':>6}"]
    b = r["bare"]
    lines.append(f"  {'core loop (no metrics)':<26} {b['wall_s']:6.3f} {b['rtf']:6.2f} {1.0:5.2f} {'':>6} {'':>8} "
                 f"{b['us_per_step']:7.0f} {b['best_cpu_s']:6.3f}")
    for c, label in LABELS.items():
        x = r[c]
        ovh = f"{x['logging_overhead'] * 100:+.1f}%" if "logging_overhead" in x else ""
        lines.append(f"  {label:<26} {x['wall_s']:6.3f} {x['rtf']:6.2f} {x['ratio_to_bare']:5.2f} "
                     f"{x['ratio_to_bare_paired_median']:6.2f} {ovh:>8} {x['us_per_step']:7.0f} {x['best_cpu_s']:6.3f}"
                     + ("" if x["all_success"] else f"  (FELL: {x['fall_cause']})"))
    if "phases" in r:
        p, w = r["phases"]["phases"], r["phases"]["wall_s"]
        lines += ["", f"Core loop, timed pieces ({r['phases']['steps']} control steps, {w:.3f} s)"]
        for key, v in p.items():
            lines.append(f"  {key:<24} {v:7.3f} s {v / w * 100:6.1f} %  {v / r['phases']['steps'] * 1e6:6.0f} us/step")
        for prof in r["profile"]:
            lines += ["", f"cProfile of run_episode, logging {prof['logging']} ({prof['total_s']:.3f} s under the "
                      "profiler)"]
            rows = [*(prof["top"] if prof["logging"] == "both" else ()), *(k for k in prof["key"] if k["calls"])]
            lines += [f"  {k['cumtime_s']:7.3f} s {k['fraction'] * 100:5.1f} %  {k['calls']:>7} calls  {k['function']}"
                      for k in rows]
    if "memory" in r:
        lines += ["", "Memory, MCAP + Rerun logging on (fresh process each, after a 1 s warm-up episode)"]
        for w, x in r["memory"].items():
            lines.append(f"  {w}: failed: {x['error']}" if "error" in x else
                         f"  {w:<5} {x['sim_s']:6.2f} s simulated: tracemalloc peak "
                         f"{x['tracemalloc_peak_bytes'] / mb:6.2f} MiB, RSS growth {x['rss_growth_bytes'] / mb:6.1f} MiB")
    lines += ["", f"Summary (benchmark took {r['bench_wall_s']:.0f} s)"]
    lines += [f"  {'PASS' if v['pass'] else 'FAIL'}  {v['check']:<38} {v['value']:>8}  target {v['target']:<13} "
              f"({v['cross_check']})" for v in r["verdicts"]]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per configuration (best counts)")
    parser.add_argument("--motions", type=Path, default=br.DEFAULT_MOTIONS)
    parser.add_argument("--clip", default=br.DEFAULT_CLIP, help="a TWIST2 .pkl under --motions")
    parser.add_argument("--no-memory", action="store_true")
    parser.add_argument("--no-profile", action="store_true")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--memory-child", choices=("short", "long"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_child:
        print(json.dumps(br.memory_child(args.memory_child, args.motions, args.clip).to_dict()))
        return
    r = {**measure(args), "environment": stamp_dict()}
    print(json.dumps(r, indent=2, default=str) if args.json else report(r))


if __name__ == "__main__":
    main()
