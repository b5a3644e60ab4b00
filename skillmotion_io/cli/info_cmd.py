"""``skillmotion info``: a readable summary of an asset or a library."""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path
from typing import Any

from skillmotion_io.cli.common import EXIT_OK, add_json_flag, add_library_flag, load_asset, print_json
from skillmotion_io.library.store import Library, is_library
from skillmotion_io.model.asset import SkillAsset


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "info", help="summarise an asset or a library",
        description="Print frames, rate, duration, labels, embodiment and admission status of an asset, "
                    "or the contents of a library. PATH is an asset file, a library, or an asset id with "
                    "--library (LIB#ID also works).")
    p.add_argument("paths", nargs="+", metavar="PATH")
    add_library_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def asset_summary(asset: SkillAsset, where: str) -> dict[str, Any]:
    traj = asset.trajectory
    sem = asset.semantic
    return {
        "id": asset.id, "path": where, "label": sem.label, "aliases": list(sem.aliases),
        "frames": traj.num_frames, "fps": traj.fps, "duration_s": round(traj.duration_s, 4),
        "joints": traj.num_joints, "dtype": traj.dtype, "embodiment": asset.execution.embodiment,
        "locked_joints": list(asset.execution.locked_joints), "status": asset.status,
        "motion_type": sem.attributes.motion_type, "direction": sem.attributes.direction,
        "speed_mps": sem.attributes.speed_mps, "source_kind": sem.provenance.source_kind,
        "dataset": sem.provenance.dataset, "original_file": sem.provenance.original_file,
        "licence": sem.provenance.licence, "bodies": len(traj.body_names or ()),
        "entry_window": list(asset.boundary.entry.window), "exit_window": list(asset.boundary.exit.window),
        "content_sha256": traj.content_sha256(),
    }


def library_summary(path: Path) -> dict[str, Any]:
    with Library(path) as lib:
        entries = list(lib.entries.values())
        frames = sum(e.length for e in entries)
        fps = Counter(e.metadata["trajectory"]["fps"] for e in entries)
        return {
            "id": str(path), "path": str(path), "kind": "library", "assets": len(entries), "frames": frames,
            "duration_s": round(sum(e.length / e.metadata["trajectory"]["fps"] for e in entries), 3),
            "rates_hz": {str(k): v for k, v in fps.items()},
            "labels": dict(Counter(e.label for e in entries).most_common()),
            "status": dict(Counter(e.status for e in entries)),
            "partitions": len(lib.partitions), "generation": lib.generation,
        }


def print_asset(s: dict[str, Any]) -> None:
    aliases = f" (aliases: {', '.join(s['aliases'])})" if s["aliases"] else ""
    locked = f", locked: {', '.join(s['locked_joints'])}" if s["locked_joints"] else ""
    speed = f" at {s['speed_mps']:.2f} m/s" if s["speed_mps"] is not None else ""
    print(f"{s['id']}  [{s['path']}]")
    print(f"  label      {s['label']}{aliases}")
    print(f"  motion     {s['motion_type']}, {s['direction']}{speed}")
    print(f"  frames     {s['frames']} at {s['fps']:g} Hz = {s['duration_s']:.2f} s, {s['dtype']}")
    print(f"  embodiment {s['embodiment']} ({s['joints']} joints{locked}), {s['bodies']} bodies")
    print(f"  boundaries entry frames {s['entry_window']}, exit frames {s['exit_window']}")
    print(f"  status     {s['status']}")
    print(f"  source     {s['source_kind']}: {s['dataset']} / {s['original_file']} ({s['licence']})")


def print_library(s: dict[str, Any]) -> None:
    print(f"{s['path']}: library of {s['assets']} assets, {s['frames']} frames ({s['duration_s']:.1f} s)")
    print(f"  status  {', '.join(f'{k} {v}' for k, v in s['status'].items()) or '-'}")
    print(f"  rates   {', '.join(f'{k} Hz: {v}' for k, v in s['rates_hz'].items()) or '-'}")
    top = list(s["labels"].items())[:12]
    print(f"  labels  {', '.join(f'{k} ({v})' for k, v in top) or '-'}{' ...' if len(s['labels']) > 12 else ''}")


def run(args: argparse.Namespace) -> int:
    summaries = []
    for spec in args.paths:
        if args.library is None and is_library(Path(spec)):
            summaries.append(library_summary(Path(spec)))
        else:
            where, asset = load_asset(spec, args.library)
            summaries.append(asset_summary(asset, where))
    if args.json:
        print_json(summaries if len(summaries) > 1 else summaries[0])
    else:
        for s in summaries:
            (print_library if s.get("kind") == "library" else print_asset)(s)
    return EXIT_OK
