"""Memory of a long process that logs many episodes (target: flat RSS).

    python bench/bench_memory.py [--episodes 200] [--seconds 1.0] [--json]

Runs ``--episodes`` short episodes one after another in one process, through ``run_asset``
(the path batch runs and benchmarks take), with the ``kinematic`` tracker on a generated
clip, each logged to both MCAP and Rerun; and, as the baseline, the same episodes without
logging. Each mode runs in a fresh child process of its own, so one cannot inflate the
other. Prints the resident set size after episode 10 and after the last one, their ratio,
and the number of OS threads, for both modes. Target (read from the figures, never
asserted): logged RSS after the last episode within 10 % of its value after episode 10.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

from skillmotion_io.environment_stamp import stamp_dict

WARMUP = 10


def rss_mib() -> float:
    """Resident set size of this process, MiB (Linux /proc; psutil elsewhere)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import psutil

    return psutil.Process().memory_info().rss / 2**20


def os_threads() -> int:
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        import threading

        return threading.active_count()


def child(episodes: int, seconds: float, logged: bool) -> dict:
    from skillmotion_io.motion.synthetic import SKILLS, generated_clip
    from skillmotion_runner.jobs import RunJob, run_asset

    asset = generated_clip(SKILLS[0], seconds=seconds, seed=0, created="2026-01-01T00:00:00Z")
    out: dict = {"episodes": episodes, "logged": logged, "rss_mib": {}, "threads": {}}
    with tempfile.TemporaryDirectory(prefix="skm-bench-memory-") as tmp:
        for i in range(episodes):
            # Fixed file names, overwritten each episode: disk use stays constant too.
            job = RunJob(asset=asset.id, tracker="kinematic", seed=i, log="all" if logged else "none",
                         rrd=str(Path(tmp) / "episode.rrd") if logged else None,
                         mcap=str(Path(tmp) / "episode.mcap") if logged else None)
            record = run_asset(asset, job)
            if logged and i == 0:
                out["rrd_bytes"] = Path(tmp, "episode.rrd").stat().st_size
                out["mcap_bytes"] = Path(tmp, "episode.mcap").stat().st_size
                out["simulated_s"] = record["duration_s"]
            n = i + 1
            if n in (1, WARMUP, episodes) or n % 50 == 0:
                out["rss_mib"][n] = rss_mib()
                out["threads"][n] = os_threads()
    return out


def run_child(episodes: int, seconds: float, logged: bool) -> dict:
    args = [sys.executable, __file__, "--child", "logged" if logged else "none", "--episodes", str(episodes),
            "--seconds", str(seconds)]
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")])))
    res = subprocess.run(args, capture_output=True, text=True, check=True, env=env, cwd=root)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seconds", type=float, default=1.0, help="length of the generated clip")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--child", choices=("logged", "none"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.episodes <= WARMUP:
        parser.error(f"--episodes must be more than {WARMUP}")
    if args.child:
        print(json.dumps(child(args.episodes, args.seconds, args.child == "logged")))
        return

    results = {"episodes": args.episodes, "clip_seconds": args.seconds, "python": platform.python_version(),
               "environment": stamp_dict(),
               "logged": run_child(args.episodes, args.seconds, True),
               "baseline": run_child(args.episodes, args.seconds, False)}
    for mode in ("logged", "baseline"):
        r = results[mode]
        r["rss_mib"] = {int(k): v for k, v in r["rss_mib"].items()}
        r["threads"] = {int(k): v for k, v in r["threads"].items()}
        r["ratio_last_over_warm"] = r["rss_mib"][args.episodes] / r["rss_mib"][WARMUP]
    if args.json:
        print(json.dumps(results, indent=2))
        return
    n = args.episodes
    lg, bl = results["logged"], results["baseline"]
    print(f"memory over {n} episodes in one process (kinematic tracker, {args.seconds:g} s generated clip, "
          f"{lg.get('simulated_s'):.2f} s simulated per episode, Python {results['python']})")
    rows = [
        ("logged (MCAP + Rerun): RSS after episode 10", f"{lg['rss_mib'][WARMUP]:.1f} MiB", ""),
        (f"  RSS after episode {n}", f"{lg['rss_mib'][n]:.1f} MiB", ""),
        (f"  ratio {n} / 10", f"{lg['ratio_last_over_warm']:.3f}", "<= 1.10"),
        ("  OS threads after 10 / last", f"{lg['threads'][WARMUP]} / {lg['threads'][n]}", ""),
        ("  one episode's .rrd / .mcap", f"{lg['rrd_bytes'] / 1024:.0f} / {lg['mcap_bytes'] / 1024:.0f} KiB", ""),
        ("baseline (no logging): RSS after episode 10", f"{bl['rss_mib'][WARMUP]:.1f} MiB", ""),
        (f"  RSS after episode {n}", f"{bl['rss_mib'][n]:.1f} MiB", ""),
        (f"  ratio {n} / 10", f"{bl['ratio_last_over_warm']:.3f}", ""),
        ("  OS threads after 10 / last", f"{bl['threads'][WARMUP]} / {bl['threads'][n]}", ""),
        ("logged growth 10 -> last over baseline growth",
         f"{lg['rss_mib'][n] - lg['rss_mib'][WARMUP]:+.1f} / {bl['rss_mib'][n] - bl['rss_mib'][WARMUP]:+.1f} MiB", ""),
    ]
    width = max(len(a) for a, _, _ in rows)
    for name, value, target in rows:
        print(f"  {name:<{width}}  {value:>18}  {('target ' + target) if target else ''}")
    series = ", ".join(f"{k}: {v:.0f}" for k, v in sorted(lg["rss_mib"].items()))
    print(f"  logged RSS by episode (MiB): {series}")


if __name__ == "__main__":
    main()
