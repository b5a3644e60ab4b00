"""Composition speed: an 8-skill program over a 500-asset and a 3,000-asset library (target:
under 100 ms for 500 assets).

    python bench/bench_compose.py [--motions DIR] [--repeats N] [--json]

The libraries hold the segmented clips of ../shared/motions (about 400 real assets) plus
copies of them under new ids until they reach the size (copies keep labels, so each
label is served by proportionally more assets, which is what makes matching cost grow).
Printed per size: opening the library and loading the plan's assets, planning, and
composing (state-conditioned matching over every asset of each label, seams, validation,
rendering, metrics), best of N; and, in the same run, direct concatenation as the baseline.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

DEFAULT = Path(__file__).resolve().parents[1].parent / "shared" / "motions"
INSTRUCTION = "walk, then squat, then kick, then dance, then walk, then jump forward, then karate, then walk"


def build(motions: Path, root: Path, sizes: list[int]) -> dict[int, Path]:
    from skillmotion.pipeline import convert_into_library
    from skillmotion_io.admission import admit
    from skillmotion_io.library.store import Library
    from skillmotion_io.standing import make_standing_asset

    base = root / "base.skm-lib"
    if convert_into_library([motions], base, segment=True, workers=2)["failed"]:
        raise SystemExit(f"converting {motions} failed")
    with Library(base) as lib:
        real = [lib.get(i) for i in lib.ids() if lib.entry(i).status in ("admitted", "repaired")]
    out = {}
    for size in sizes:
        path = root / f"lib{size}.skm-lib"
        assets = list(real)
        k = 0
        while len(assets) < size:
            src = real[k % len(real)]
            assets.append(src.replace(id=f"{src.id}~copy{k // len(real)}"))
            k += 1
        with Library(path, mode="a") as lib:
            lib.add_many(assets[:size])
            lib.add(admit(make_standing_asset(), motion=True))
        out[size] = path
    return out


def measure(path: Path, repeats: int) -> dict:
    from composer.api import compose_labels
    from composer.library_source import SkillSource
    from composer.planner import OfflinePlanner, Vocabulary
    from skillmotion_io.library.store import Library

    t0 = time.perf_counter()
    with Library(path) as lib:
        vocab = Vocabulary.from_entries(SkillSource.from_library(lib, set()).entries)
        t1 = time.perf_counter()
        plan = OfflinePlanner().plan(INSTRUCTION, vocab)
        t2 = time.perf_counter()
        source = SkillSource.from_library(lib, set(plan.labels))
    t3 = time.perf_counter()
    served = {label: len(source.clips.get(label, [])) for label in dict.fromkeys(plan.labels)}
    best = {}
    for method in ("choreo", "direct"):
        times = []
        for _ in range(repeats):
            s = time.perf_counter()
            composed = compose_labels(plan.labels, source, method=method)
            times.append(time.perf_counter() - s)
        best[method] = min(times)
        if method == "choreo":
            no_metrics = []
            from composer.compose import Composer

            clips = {label: source.clips_for(label) for label in dict.fromkeys(plan.labels)}
            for _ in range(repeats):
                s = time.perf_counter()
                Composer(clips, standing=source.standing, profile=source.embodiment).compose(plan.labels)
                no_metrics.append(time.perf_counter() - s)
            best["choreo_core"] = min(no_metrics)
            frames = composed.asset.trajectory.num_frames
            best["seam_check"] = _seam_check_ms(source, repeats)
    return {"assets": len(Library(path).ids()), "plan": plan.labels, "assets_per_label": served,
            "open_and_vocabulary_s": t1 - t0, "plan_s": t2 - t1, "load_plan_assets_s": t3 - t2,
            "compose_ms": best["choreo"] * 1e3, "compose_core_ms": best["choreo_core"] * 1e3,
            "direct_ms": best["direct"] * 1e3, "frames": frames, "seam_check_256_ms": best["seam_check"]}


def _seam_check_ms(source, repeats: int, pairs: int = 256) -> float:
    """Building and checking ``pairs`` candidate quintic seams at once (all three durations each)."""
    import numpy as np

    from composer.choreo import SeamChecker
    from composer.config import DEFAULT_CONFIG
    from composer.validation import JointBounds
    from skillmotion_io.profiles import get_profile

    clips = [c for cs in source.clips.values() for c in cs]
    names = clips[0].asset.trajectory.joint_names
    checker = SeamChecker(JointBounds.of(get_profile(source.embodiment), names), DEFAULT_CONFIG, clips[0].fps)
    rng = np.random.default_rng(0)
    a = [clips[i] for i in rng.integers(0, len(clips), pairs)]
    b = [clips[i] for i in rng.integers(0, len(clips), pairs)]
    ends = (tuple(np.stack([getattr(c, f)[-1] for c in a]) for f in ("q", "qd", "qdd")),
            tuple(np.stack([getattr(c, f)[0] for c in b]) for f in ("q", "qd", "qdd")))
    heights = (np.array([c.pos[-1, 2] for c in a]), np.array([c.pos[0, 2] for c in b]))
    times = []
    for _ in range(repeats):
        s = time.perf_counter()
        checker.check(*ends, heights)
        times.append(time.perf_counter() - s)
    return min(times) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motions", type=Path, default=DEFAULT)
    parser.add_argument("--sizes", type=int, nargs="+", default=[500, 3000])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="skm-compose-bench-"))
    try:
        libs = build(args.motions, root, args.sizes)
        rows = [measure(libs[size], args.repeats) for size in args.sizes]
    finally:
        shutil.rmtree(root, ignore_errors=True)
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(f"plan: {' -> '.join(rows[0]['plan'])}")
    for r in rows:
        print(f"\n{r['assets']} assets (per label: {r['assets_per_label']})")
        print(f"  open library + vocabulary   {r['open_and_vocabulary_s'] * 1e3:8.1f} ms")
        print(f"  plan (offline parser)       {r['plan_s'] * 1e3:8.1f} ms")
        print(f"  load the plan's assets      {r['load_plan_assets_s'] * 1e3:8.1f} ms")
        verdict = ("n/a at this size" if r["assets"] > 600 else "PASS" if r["compose_ms"] < 100
                   else f"FAIL by {r['compose_ms'] - 100:.0f} ms")
        print(f"  compose, CHOREO             {r['compose_ms']:8.1f} ms   (target < 100 ms at 500 assets: {verdict})")
        print(f"    of which matching+seams   {r['compose_core_ms']:8.1f} ms (without metrics and validation "
              f"of the result)")
        print(f"  compose, direct (baseline)  {r['direct_ms']:8.1f} ms   ratio {r['compose_ms'] / r['direct_ms']:.1f}x")
        print(f"  composed frames             {r['frames']:8d}")
        print(f"  build + check 256 seams     {r['seam_check_256_ms']:8.1f} ms (one boundary's candidate batch)")


if __name__ == "__main__":
    main()
