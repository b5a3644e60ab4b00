"""Conversion throughput on ../shared/motions (target: all of it in under 60 s on 2 cores).

    python bench/bench_convert.py [--motions DIR] [--json]

Prints clips/s and frames/s for one worker and for two worker processes, measured in
the same run; the library is written to a temporary directory.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from skillmotion_io.environment_stamp import stamp_dict

DEFAULT = Path(__file__).resolve().parents[1].parent / "shared" / "motions"


def convert(motions: Path, workers: int, segment: bool) -> dict:
    out = Path(tempfile.mkdtemp(prefix="skm-convert-bench-"))
    try:
        args = [sys.executable, "-m", "skillmotion", "convert", str(motions), "-o",
                str(out / "lib.skm-lib"), "--workers", str(workers), "--json"] + (["--segment"] if segment else [])
        started = time.perf_counter()
        res = subprocess.run(args, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - started
        report = json.loads(res.stdout)
        return {"workers": workers, "segment": segment, "wall_s": wall, "files": report["files"],
                "assets": report["assets"], "frames_out": report["frames"], "clips_per_s": report["assets"] / wall,
                "frames_per_s": report["frames"] / wall}
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motions", type=Path, default=DEFAULT)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if not args.motions.is_dir():
        print(f"no motion data at {args.motions}: nothing to measure", file=sys.stderr)
        sys.exit(0)
    rows = [convert(args.motions, w, seg) for seg in (False, True) for w in (1, 2)]
    if args.json:
        print(json.dumps({"rows": rows, "environment": stamp_dict()}, indent=2))
        return
    print(f"skillmotion convert on {args.motions} (whole command, process start-up included)")
    for r in rows:
        print(f"  workers {r['workers']} {'--segment' if r['segment'] else '         '}  {r['wall_s']:6.2f} s  "
              f"{r['assets']:4d} assets  {r['clips_per_s']:7.1f} clips/s  {r['frames_per_s']:9.0f} frames/s (30 Hz out)")
    one, two = rows[0]["wall_s"], rows[1]["wall_s"]
    print(f"  two workers over one: {one / two:.2f}x faster (target: the whole set under 60 s on 2 cores)")


if __name__ == "__main__":
    main()
