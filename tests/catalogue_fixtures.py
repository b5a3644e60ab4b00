"""A small library for the catalogue tests: generated clips through the gate, one asset with recorded
tracker evidence, one quarantined asset, one floating asset, a composed sequence and a run's logs."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from skillmotion_io.ingest.admission import TRACKABILITY_CHECK, TrackabilityResult, add_trackability, admit
from skillmotion_io.library.store import Library
from skillmotion_io.model import Evidence, ExitFeasibility, SkillAsset, compute_boundaries
from skillmotion_io.motion.build import rebuild_trajectory
from skillmotion_io.motion.standing import make_standing_asset
from skillmotion_io.motion.synthetic import generated_clip

TRACKED = "generated/squat-1"
QUARANTINED = "generated/wave-broken"
FLOATING = "generated/wave-floating"


def tracked(asset: SkillAsset) -> SkillAsset:
    """The asset with TWIST2 evidence as the runner's check records it (a pass, exit checked at frame 100)."""
    measured = {"tracker": "twist2", "start_frame": 0, "mean_joint_error": 0.0712, "peak_joint_error": 0.2931,
                "fall_time": None, "fall_cause": None, "clip_duration_s": 4.0, "checked_exit_frames": [100],
                "latest_feasible_exit_frame": 100}
    evidence = Evidence(check=TRACKABILITY_CHECK, result="pass", tool="skillmotion.runner/twist2",
                        tool_version="0", time="2026-01-01T00:00:00Z", measured=measured)
    feasibility = ExitFeasibility(feasible=True, latest_feasible_frame=100, tracker="twist2", transition_s=0.5,
                                  stand_s=1.5, checked_frames=(100,))
    return add_trackability(asset, [TrackabilityResult(evidence=evidence, exit_feasibility=feasibility)])


def lifted(asset: SkillAsset, dz: float) -> SkillAsset:
    traj = asset.trajectory
    root = np.asarray(traj.root_pos, dtype=np.float64).copy()
    root[:, 2] += dz
    fixed = rebuild_trajectory(traj, root_pos=root)
    return asset.replace(trajectory=fixed, boundary=compute_boundaries(fixed))


def broken(asset: SkillAsset) -> SkillAsset:
    """Joint positions far outside the limits: the gate quarantines it (SKM403, not repairable)."""
    traj = asset.trajectory
    q = np.asarray(traj.joint_pos, dtype=np.float64).copy()
    q[:, 3] += 4.0
    fixed = rebuild_trajectory(traj, joint_pos=q)
    return asset.replace(trajectory=fixed, boundary=compute_boundaries(fixed))


def build_library(path: Path) -> Path:
    assets = []
    for i in range(2):
        for skill in ("wave", "squat", "walk_forward"):
            a = generated_clip(skill, seconds=4.0, seed=i)
            assets.append(admit(a.replace(id=f"generated/{skill.split('_')[0]}-{i}"), motion=True))
    assets = [tracked(a) if a.id == TRACKED else a for a in assets]
    wave = generated_clip("wave", seconds=3.0, seed=5)
    assets.append(admit(broken(wave).replace(id=QUARANTINED), motion=True))
    assets.append(admit(lifted(wave, 0.3).replace(id=FLOATING), motion=True))
    assets.append(admit(make_standing_asset(), motion=True))
    with Library(path, mode="a") as lib:
        lib.add_many(assets)
    return path


def add_composed(library: Path) -> str:
    """Compose squat then wave into the library (through the gate); returns the composed id."""
    from skillmotion.pipeline import compose_into

    outcome = compose_into(library, labels=["squat", "wave"], output=library)
    return outcome.written.id


def write_runs(folder: Path, asset_id: str) -> list[Path]:
    """Log files named as `skillmotion run` names them (their content does not matter to the catalogue)."""
    from skillmotion_runner.jobs import safe_name

    folder.mkdir(parents=True, exist_ok=True)
    files = [folder / f"{safe_name(asset_id)}.twist2.s0{suffix}" for suffix in (".rrd", ".mcap")]
    for f in files:
        f.write_bytes(b"")
    return files


def with_label(asset: SkillAsset, label: str) -> SkillAsset:
    return asset.replace(semantic=replace(asset.semantic, label=label))
