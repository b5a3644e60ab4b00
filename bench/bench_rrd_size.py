"""Size of a run's Rerun recording per mesh detail, with and without the reference ghost.

    SKILLMOTION_ASSET_MIRROR=../shared/trackers/twist2 \\
        python bench/bench_rrd_size.py [--clip twist2/example_motions/0807_yanjie_walk_008.pkl] [--json]

Converts one real clip (default: a TWIST2 example walk from ``../shared/motions``) to a
``.skm.zarr`` asset, runs it once with the TWIST2 tracker (``--tracker``), keeping the episode's
header, steps, events and record in memory, and replays that same episode into a
``RerunEpisodeLogger`` per detail (``full``, ``simplified``, ``none``) and ghost setting, so
every file holds the same run length. Prints each file's size and how many ``Mesh3D`` rows it
holds. ``--save-records FILE`` pickles the captured episode, so another checkout's logger can be
fed the identical run.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from skillmotion_io.environment_stamp import stamp_dict

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DEFAULT_CLIP = "twist2/example_motions/0807_yanjie_walk_008.pkl"


@dataclass
class Captured:
    """An ``EpisodeLogger`` that keeps what it is given, to replay it into other loggers."""

    header: Any = None
    steps: list = field(default_factory=list)
    events: list = field(default_factory=list)  # (index of the step before, event)
    record: Any = None

    def open(self, header: Any) -> None:
        self.header = header

    def step(self, record: Any) -> None:
        self.steps.append(record)

    def event(self, event: Any) -> None:
        self.events.append((len(self.steps), event))

    def close(self, record: Any) -> None:
        self.record = record

    def replay(self, logger: Any) -> None:
        logger.open(self.header)
        events = list(self.events)
        for i, s in enumerate(self.steps):
            logger.step(s)
            while events and events[0][0] == i + 1:
                logger.event(events.pop(0)[1])
        for _, e in events:
            logger.event(e)
        logger.close(self.record)


def capture(clip: Path, tracker: str, work: Path) -> tuple[Captured, Path]:
    from skillmotion_io.codecs import write_asset
    from skillmotion_io.ingest.convert_job import SourceFile, convert_file
    from skillmotion_io.io import read_asset
    from skillmotion_runner.episode_config import EpisodeConfig
    from skillmotion_runner.execute import run_episode
    from skillmotion_runner.jobs import tracker_for
    from skillmotion_runner.reference import Reference

    asset = convert_file(SourceFile(path=clip, dataset=clip.parts[-3], licence=None, explicit=True)).assets[0]
    zarr = work / f"{clip.stem}.skm.zarr"
    write_asset(asset, zarr)
    cap = Captured()
    run_episode(Reference.of_asset(read_asset(zarr)), tracker_for(tracker), EpisodeConfig(), (cap,))
    return cap, zarr


def measure(cap: Captured, work: Path) -> list[dict[str, Any]]:
    from skillmotion_runner.logs.rerun_log import MESH_DETAILS, RerunEpisodeLogger
    from skillmotion_runner.logs.testing import rrd_component_rows

    rows = []
    for detail in MESH_DETAILS:
        for ghost in (True, False):
            path = work / f"{detail}{'_ghost' if ghost else ''}.rrd"
            cap.replay(RerunEpisodeLogger(path, meshes=detail, ghost=ghost))
            meshes = rrd_component_rows(path, "Mesh3D:vertex_positions")
            rows.append({"meshes": detail, "ghost": ghost, "bytes": path.stat().st_size,
                         "mesh_rows": sum(meshes.values())})
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motions", type=Path, default=ROOT.parent / "shared" / "motions")
    ap.add_argument("--clip", default=DEFAULT_CLIP, help="a clip under --motions")
    ap.add_argument("--tracker", default="twist2")
    ap.add_argument("--save-records", type=Path, metavar="FILE", help="pickle the captured episode here")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    os.environ.setdefault("SKILLMOTION_ASSET_MIRROR", str(ROOT.parent / "shared" / "trackers" / "twist2"))
    with tempfile.TemporaryDirectory(prefix="skm-bench-rrd-") as tmp:
        cap, zarr = capture(args.motions / args.clip, args.tracker, Path(tmp))
        if args.save_records:
            args.save_records.write_bytes(pickle.dumps(vars(cap)))
        rows = measure(cap, Path(tmp))
    summary = {"clip": args.clip, "tracker": args.tracker, "steps": len(cap.steps),
               "duration_s": round(float(cap.steps[-1].time), 2) if cap.steps else 0.0, "files": rows,
               "environment": stamp_dict()}
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"{args.clip} with {args.tracker}: {summary['steps']} steps ({summary['duration_s']} s)")
    print(f"{'meshes':11} {'ghost':6} {'MB':>7} {'Mesh3D rows':>12}")
    for r in rows:
        print(f"{r['meshes']:11} {'yes' if r['ghost'] else 'no':6} {r['bytes'] / 1e6:7.2f} {r['mesh_rows']:12d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
