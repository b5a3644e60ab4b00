"""What a G1 physics step costs, and whether a cheaper setting changes tracking outcomes.

    python bench/studies/physics_cost.py [--variants baseline,floor_only,...] [--json]

Each variant is the tracker's scene with one MuJoCo setting changed (the cached scene is never
touched: the episode gets a copy). Every variant runs TWIST2 on the tracker benchmark's 30
trajectories (``skillmotion bench trackers``: a seeded subset of the benchmark library, at most
3 s each) and on the 10 TWIST2 example walks, as lockstep batches on one core; reported are
successes, mean joint error (and how many episodes' records differ from the baseline's) and
CPU seconds. A setting is worth keeping only if the outcomes are unchanged and the time drops.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from skillmotion_bench import bench_runner as br
from skillmotion_runner.batch import run_lockstep
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.episode_metrics import EpisodeMetrics
from skillmotion_runner.records import EpisodeRecord
from skillmotion_runner.reference import Reference
from skillmotion_runner.scene import Scene, build_scene
from skillmotion_runner.stepping import Episode
from skillmotion_runner.trackers import make_tracker
from skillmotion_runner.trackers.base import Tracker


def _floor_only(m: mujoco.MjModel, scene: Scene) -> None:
    robot = np.arange(m.ngeom) != scene.floor_geom  # robot geoms collide with the floor, not with each other
    m.geom_contype[robot] = 2
    m.geom_conaffinity[robot] = 1


VARIANTS: dict[str, Callable[[mujoco.MjModel, Scene], None]] = {
    "baseline": lambda m, s: None,
    "floor_only": _floor_only,
    "tolerance_1e-6": lambda m, s: setattr(m.opt, "tolerance", 1e-6),
    "ls_iterations_10": lambda m, s: setattr(m.opt, "ls_iterations", 10),
    "island_off": lambda m, s: setattr(m.opt, "disableflags", m.opt.disableflags | int(mujoco.mjtDisableBit.mjDSBL_ISLAND)),
    "solver_cg": lambda m, s: setattr(m.opt, "solver", int(mujoco.mjtSolver.mjSOL_CG)),
}


@dataclass(frozen=True)
class Outcome:
    variant: str
    cpu_s: float
    sim_s: float
    bench30_success: int
    bench30_mean_joint_error: float
    walks10_success: int
    walks10_mean_joint_error: float
    records_differing: int | None  # episodes whose record (less wall_s) differs from the baseline's


def references(library: Path, motions: Path) -> list[tuple[str, Reference]]:
    """The tracker benchmark's 30 trajectories (at most 3 s) and the 10 TWIST2 example walks."""
    from skillmotion_bench.driver import TRACKER_HORIZON_S, TRACKER_SUBSET, _subset
    from skillmotion_io.library.store import Library

    out = []
    with Library(library) as lib:
        for aid in _subset(library, TRACKER_SUBSET):
            traj = lib.get(aid).trajectory
            if traj.duration_s > TRACKER_HORIZON_S:
                n = int(round(TRACKER_HORIZON_S * traj.fps)) + 1
                traj = traj.with_arrays(**{k: v[:n] for k, v in traj.arrays().items()})
            out.append(("bench30", Reference(traj, aid)))
    for i in range(1, 11):
        traj, name = br.load_walk(motions, f"twist2/example_motions/0807_yanjie_walk_{i:03d}.pkl")
        out.append(("walks10", Reference(traj, name)))
    return out


def run_variant(name: str, items: list[tuple[str, Reference]], tracker: Tracker) -> tuple[float, list[EpisodeRecord]]:
    base = build_scene(tracker.spec.scene_config())
    model = copy.copy(base.model)  # MjModel's copy is deep
    VARIANTS[name](model, base)
    scene = replace(base, model=model)

    def start(ref: Reference) -> Any:
        def go(tr: Tracker) -> Any:
            metrics = EpisodeMetrics(ref)
            ep = Episode(ref, tr.spec, EpisodeConfig(), observer=metrics, scene=scene)
            metrics.open(ep)
            tr.reset(ref, ep.observation)
            return ep, lambda: metrics.finish(ep)
        return go

    with br.one_core():
        cpu = time.process_time()
        records = run_lockstep([start(ref) for _, ref in items], tracker)
        cpu = time.process_time() - cpu
    return cpu, records


def measure(variants: list[str], library: Path, motions: Path) -> list[Outcome]:
    items = references(library, motions)
    tracker = make_tracker("twist2")
    strip = lambda r: {k: v for k, v in r.to_dict().items() if k != "wall_s"}  # noqa: E731
    baseline: list[dict[str, Any]] | None = None
    out = []
    for name in variants:
        cpu, records = run_variant(name, items, tracker)
        dicts = [strip(r) for r in records]
        if name == "baseline":
            baseline = dicts
        groups = {g: [r for (gg, _), r in zip(items, records) if gg == g] for g in ("bench30", "walks10")}
        out.append(Outcome(
            variant=name, cpu_s=cpu, sim_s=sum(r.duration_s for r in records),
            bench30_success=sum(r.success for r in groups["bench30"]),
            bench30_mean_joint_error=float(np.mean([r.mean_joint_error for r in groups["bench30"]])),
            walks10_success=sum(r.success for r in groups["walks10"]),
            walks10_mean_joint_error=float(np.mean([r.mean_joint_error for r in groups["walks10"]])),
            records_differing=None if baseline is None else sum(a != b for a, b in zip(dicts, baseline))))
    return out


def main() -> None:
    from skillmotion_bench.driver import DEFAULT_MOTIONS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--variants", default=",".join(VARIANTS), help=f"comma-separated, from {', '.join(VARIANTS)}")
    parser.add_argument("--library", type=Path, default=Path("bench/out/library.skm-lib"))
    parser.add_argument("--motions", type=Path, default=DEFAULT_MOTIONS)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    names = [v for v in args.variants.split(",") if v]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variant {unknown[0]!r}; known: {', '.join(VARIANTS)}")
    if "baseline" in names:
        names.remove("baseline")
    rows = measure(["baseline", *names], args.library, args.motions)
    if args.json:
        print(json.dumps([asdict(r) for r in rows]))
        return
    print(f"{'variant':<18} {'CPU s':>6} {'sim s':>6} {'bench30':>7} {'err':>7} {'walks10':>7} {'err':>7} {'differ':>6}")
    for r in rows:
        print(f"{r.variant:<18} {r.cpu_s:6.1f} {r.sim_s:6.0f} {r.bench30_success:>4}/30 {r.bench30_mean_joint_error:7.4f} "
              f"{r.walks10_success:>4}/10 {r.walks10_mean_joint_error:7.4f} "
              f"{'-' if r.records_differing is None else r.records_differing:>6}")


if __name__ == "__main__":
    main()
