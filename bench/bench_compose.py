"""Composition speed: an 8-skill program over a 500-asset and a 3,000-asset library (targets,
everything read from disk included: under 100 ms for 500 assets, under 500 ms for 3,000).

    python bench/bench_compose.py [--motions DIR] [--repeats N] [--json]

The libraries hold the segmented clips of ../shared/motions (about 400 real assets) plus
copies of them under new ids until they reach the size (copies keep labels, so each
label is served by proportionally more assets, which is what makes matching cost grow).
Printed per size: the whole composition from disk (open the library, plan, screen the
candidates from their boundary profiles, read the clips spliced, compose, validate), each
repeat with a fresh library and fresh clips (imports and the robot model loaded beforehand),
median of N; then, with the plan's clips in memory, planning and composing alone, best of N,
and direct concatenation as the baseline. ``measure_compose()`` gives the figures of record for
``skillmotion bench speed``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from skillmotion_io.environment_stamp import stamp_dict

DEFAULT = Path(__file__).resolve().parents[1].parent / "shared" / "motions"
INSTRUCTION = "walk, then squat, then kick, then dance, then walk, then jump forward, then karate, then walk"


def build(motions: Path, root: Path, sizes: list[int]) -> dict[int, Path]:
    from skillmotion.pipeline import convert_into_library
    from skillmotion_io.ingest.admission import admit
    from skillmotion_io.library.store import Library
    from skillmotion_io.motion.standing import make_standing_asset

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


SIZES = (500, 3000)


@dataclass(frozen=True)
class SizeTiming:
    """One library size: the composition from disk, median and best of the repeats, and its parts."""

    size: int  # the library size asked for
    assets: int  # skills it holds (its standing asset left out)
    ms_incl_load: float  # median: open, plan, screen, read the spliced clips, compose, validate
    ms_incl_load_best: float
    cpu_ms: float  # of that median run: the process's CPU time (on a shared machine, less than the wall time)
    open_ms: float  # of that median run: opening the library (index.json)
    screen_ms: float  # vocabulary, plan, and the candidates from their boundary profiles
    compose_ms: float  # composing, the spliced clips' frames read on first use
    candidates: int  # assets ranked
    clips_read: int  # assets whose frames were read
    repeats: int


@dataclass(frozen=True)
class ComposeTiming:
    """The 8-skill composition from disk at each library size."""

    sizes: tuple[SizeTiming, ...]

    def ms_incl_load(self, n_assets: int) -> float:
        return next(s.ms_incl_load for s in self.sizes if s.size == n_assets)

    @property
    def ms_8_skills_500_assets_incl_load(self) -> float:
        return self.ms_incl_load(500)

    @property
    def ms_8_skills_3000_assets_incl_load(self) -> float:
        return self.ms_incl_load(3000)

    def to_dict(self) -> dict[str, Any]:
        return {f"ms_8_skills_{s.size}_assets_incl_load": round(s.ms_incl_load, 1) for s in self.sizes} | \
            {"sizes": [asdict(s) for s in self.sizes]}


def compose_from_disk(path: Path) -> tuple[Any, dict[str, float | int]]:
    """The 8-skill composition as ``skillmotion compose`` does it, from a library not opened yet."""
    from skillmotion_composer.api import compose_labels
    from skillmotion_composer.library_source import LibrarySkills
    from skillmotion_composer.planner import OfflinePlanner
    from skillmotion_io.library.store import Library

    c0, t0 = time.process_time(), time.perf_counter()
    with Library(path) as lib:
        t1 = time.perf_counter()
        skills = LibrarySkills(lib)
        plan = OfflinePlanner().plan(INSTRUCTION, skills.vocabulary)
        source = skills.source(set(plan.labels))
        t2 = time.perf_counter()
        composed = compose_labels(plan.labels, source)
        t3 = time.perf_counter()
    cpu = time.process_time() - c0
    clips = {c.id: c for cs in source.clips.values() for c in cs}
    return composed, {"total_ms": (t3 - t0) * 1e3, "cpu_ms": cpu * 1e3, "open_ms": (t1 - t0) * 1e3, "screen_ms": (t2 - t1) * 1e3,
                      "compose_ms": (t3 - t2) * 1e3, "candidates": len(clips),
                      "clips_read": sum(c.loaded for c in clips.values())}


def measure_size(size: int, path: Path, repeats: int) -> SizeTiming:
    runs = [compose_from_disk(path)[1] for _ in range(repeats)]
    totals = [r["total_ms"] for r in runs]
    mid = sorted(runs, key=lambda r: r["total_ms"])[(len(runs) - 1) // 2]
    with_lib = _count_assets(path)
    return SizeTiming(size=size, assets=with_lib, ms_incl_load=statistics.median(totals), ms_incl_load_best=min(totals),
                      cpu_ms=mid["cpu_ms"], open_ms=mid["open_ms"], screen_ms=mid["screen_ms"], compose_ms=mid["compose_ms"],
                      candidates=int(mid["candidates"]), clips_read=int(mid["clips_read"]), repeats=repeats)


def _count_assets(path: Path) -> int:
    """The library's skills, the standing asset left out (a size of 500 is 500 skills and a standing asset)."""
    from skillmotion_io.library.store import Library

    with Library(path) as lib:
        return sum(1 for e in lib.entries.values() if e.label != "stand")


def measure_compose(n_assets: tuple[int, ...] = SIZES, *, motions: Path = DEFAULT, repeats: int = 5,
                    libraries: dict[int, Path] | None = None) -> ComposeTiming:
    """The 8-skill composition from disk over libraries of ``n_assets`` skills built from ``motions``
    (or the given ``libraries``), after one warm-up composition (imports, robot model)."""
    if libraries is not None:
        compose_from_disk(libraries[min(n_assets)])
        return ComposeTiming(tuple(measure_size(n, libraries[n], repeats) for n in n_assets))
    root = Path(tempfile.mkdtemp(prefix="skm-compose-bench-"))
    try:
        return measure_compose(n_assets, repeats=repeats, libraries=build(motions, root, list(n_assets)))
    finally:
        shutil.rmtree(root, ignore_errors=True)


def measure(path: Path, repeats: int) -> dict:
    from skillmotion_composer.api import compose_labels
    from skillmotion_composer.library_source import SkillSource
    from skillmotion_composer.planner import OfflinePlanner, Vocabulary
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
            from skillmotion_composer.compose import Composer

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

    from skillmotion_composer.choreo import SeamChecker
    from skillmotion_composer.config import DEFAULT_CONFIG
    from skillmotion_composer.validation import JointBounds
    from skillmotion_io.embodiment_profiles import get_profile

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
        timing = measure_compose(tuple(args.sizes), repeats=args.repeats, libraries=libs)
        rows = [measure(libs[size], args.repeats) for size in args.sizes]
    finally:
        shutil.rmtree(root, ignore_errors=True)
    if args.json:
        print(json.dumps({"from_disk": timing.to_dict(), "in_memory": rows, "environment": stamp_dict()}, indent=2))
        return
    print(f"plan: {' -> '.join(rows[0]['plan'])}")
    for r, t in zip(rows, timing.sizes):
        target = {500: 100, 3000: 500}.get(t.size)
        print(f"\n{r['assets']} assets (per label: {r['assets_per_label']})")
        print(f"  compose from disk, CHOREO   {t.ms_incl_load:8.1f} ms   median of {t.repeats} (best "
              f"{t.ms_incl_load_best:.1f}; CPU {t.cpu_ms:.1f} ms)" + (f"; target < {target} ms" if target else ""))
        print(f"    open the library          {t.open_ms:8.1f} ms")
        print(f"    plan + screen candidates  {t.screen_ms:8.1f} ms ({t.candidates} assets ranked from their "
              "boundary profiles)")
        print(f"    compose                   {t.compose_ms:8.1f} ms ({t.clips_read} clips read from disk)")
        print(f"  open library + vocabulary   {r['open_and_vocabulary_s'] * 1e3:8.1f} ms")
        print(f"  plan (offline parser)       {r['plan_s'] * 1e3:8.1f} ms")
        print(f"  load the plan's assets      {r['load_plan_assets_s'] * 1e3:8.1f} ms")
        print(f"  compose, CHOREO, in memory  {r['compose_ms']:8.1f} ms   best of N, the plan's clips loaded")
        print(f"    of which matching+seams   {r['compose_core_ms']:8.1f} ms (without metrics and validation "
              f"of the result)")
        print(f"  compose, direct (baseline)  {r['direct_ms']:8.1f} ms   ratio {r['compose_ms'] / r['direct_ms']:.1f}x")
        print(f"  composed frames             {r['frames']:8d}")
        print(f"  build + check 256 seams     {r['seam_check_256_ms']:8.1f} ms (one boundary's candidate batch)")


if __name__ == "__main__":
    main()
