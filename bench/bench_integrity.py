"""The cost of checking content checksums on every library read (skillmotion_io.integrity).

    python bench/bench_integrity.py [--assets 2000] [--frames 300] [--repeats 3] [--json]

Reads every asset of a generated library three ways in the same run, on the same store: one by one
(``Library.get``) and in bulk (``Library.get_many``), each with the check on (the default) and off
(``SKILLMOTION_VERIFY=0``), and hashes the same arrays alone. Prints the times and the ratio checked /
unchecked; the best of ``--repeats`` runs of each is kept.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from skillmotion_bench.stats import best_time
from skillmotion_io.integrity import VERIFY_ENV
from skillmotion_io.library.store import Library
from skillmotion_io.model.trajectory import content_sha256
from skillmotion_io.motion.synthetic import SKILLS, generated_clip


def build(path: Path, n: int, frames: int) -> None:
    seconds = (frames - 1) / 30.0
    with Library(path, mode="a") as lib:
        batch = []
        for i in range(n):
            batch.append(generated_clip(SKILLS[i % 3], seconds=seconds, seed=i, created="2026-01-01T00:00:00Z")
                         .replace(id=f"bench/{i:05d}"))
            if len(batch) == 500:
                lib.add_many(batch)
                batch.clear()
        if batch:
            lib.add_many(batch)


def measure(path: Path, repeats: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    with Library(path) as lib:
        ids = lib.ids()
        for verify in ("1", "0"):
            os.environ[VERIFY_ENV] = verify
            out[f"get_s_verify_{verify}"] = best_time(lambda: [lib.get(i) for i in ids], repeats)
            out[f"get_many_s_verify_{verify}"] = best_time(lambda: lib.get_many(ids), repeats)
        os.environ.pop(VERIFY_ENV, None)
        arrays = [lib.read_arrays(i)[1] for i in ids]
        out["hash_only_s"] = best_time(lambda: [content_sha256(a) for a in arrays], repeats)
        out["bytes"] = int(sum(v.nbytes for a in arrays for v in a.values()))
    out["assets"] = len(ids)
    out["get_ratio"] = out["get_s_verify_1"] / out["get_s_verify_0"]
    out["get_many_ratio"] = out["get_many_s_verify_1"] / out["get_many_s_verify_0"]
    out["hash_mb_per_s"] = out["bytes"] / 1e6 / out["hash_only_s"]
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--assets", type=int, default=2000)
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-integrity-"))
    try:
        t0 = time.perf_counter()
        build(tmp / "lib.skm-lib", args.assets, args.frames)
        built = time.perf_counter() - t0
        r = measure(tmp / "lib.skm-lib", args.repeats)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    r["build_s"] = built
    if args.json:
        print(json.dumps(r, indent=2))
        return
    print(f"library of {r['assets']} assets x {args.frames} frames ({r['bytes'] / 1e6:.0f} MB of arrays), built in "
          f"{built:.1f} s")
    print(f"  get, one by one: {r['get_s_verify_1']:.3f} s checked, {r['get_s_verify_0']:.3f} s unchecked "
          f"(x{r['get_ratio']:.2f})")
    print(f"  get_many, bulk:  {r['get_many_s_verify_1']:.3f} s checked, {r['get_many_s_verify_0']:.3f} s "
          f"unchecked (x{r['get_many_ratio']:.2f})")
    print(f"  hashing alone:   {r['hash_only_s']:.3f} s ({r['hash_mb_per_s']:.0f} MB/s)")


if __name__ == "__main__":
    main()
