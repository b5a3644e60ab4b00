"""``skillmotion view``: replay an asset, a composed sequence or a run in Rerun, or render it to PNG."""

from __future__ import annotations

import argparse
import contextlib
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from skillmotion_io.cli import args as args_
from skillmotion_io.cli.common import EXIT_OK, add_json_flag, print_json
from skillmotion_io.cli.outputs import check_output
from skillmotion_io.core.errors import UsageError
from skillmotion_runner.logs.mesh_detail import DEFAULT_MESHES, MESH_DETAILS

DEFAULT_WINDOW = "1280x720"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view", help="replay an asset, a composed sequence or a run in Rerun (or render a PNG)",
        description="Write a Rerun recording (.rrd) of PATH with a default layout: the G1 with its real meshes, "
                    "joint positions per joint, root height and velocity, foot contacts and their confidence, on "
                    "the timelines 'time' (s) and 'frame' (or 'step' for runs). PATH is an asset file "
                    "(.skm.zarr, .skm.zip, .mcap), LIB#ID or an id with --library; a composed sequence adds its "
                    "segment table and each boundary's d and decision; a run's MCAP log (skillmotion run "
                    "--mcap) shows the executed robot with the reference as a translucent ghost, tracking "
                    "error, torques, events (a fall) and the run's summary. Open the file with 'rerun FILE.rrd', "
                    "or use --spawn. What it writes: the recording, at --rrd OUT or else PATH's stem + .rrd in "
                    "the current directory (an existing file is replaced only with --force); with --screenshot and "
                    "neither --rrd nor --spawn, only the PNG: the recording it renders from goes to a temporary "
                    "directory that is removed afterwards, whether the picture succeeds or not.",
        epilog="Examples: skillmotion view seq.skm.zip  |  skillmotion view run.mcap --compare other.mcap  |  "
               "skillmotion view squat.skm.zip --screenshot squat.png --frame 75")
    p.add_argument("path", metavar="PATH", help="asset file, LIB#ID, an id with --library, or a run's .mcap log")
    p.add_argument("--library", "-L", type=Path, metavar="LIB", help="the library that PATH (and OTHER) ids refer to")
    p.add_argument("--rrd", type=Path, metavar="OUT",
                   help="write the recording here (default: PATH's stem + .rrd in the current directory; with "
                        "--screenshot alone, a temporary file that is removed afterwards)")
    p.add_argument("--compare", metavar="OTHER",
                   help="a second asset or run, shown side by side (1.5 m to the left) on the same timeline: "
                        "entities under /a and /b")
    p.add_argument("--meshes", choices=MESH_DETAILS, default=DEFAULT_MESHES,
                   help="how the robot is drawn: full (the model's own meshes), simplified (vertices merged on a "
                        "4 mm grid) or none (an ellipsoid per body: the smallest file); default "
                        f"{DEFAULT_MESHES}")
    p.add_argument("--spawn", action="store_true", help="open the recording in the Rerun viewer when written")
    p.add_argument("--screenshot", type=Path, metavar="OUT.png",
                   help="render the layout to a PNG in a headless Rerun viewer (needs Vulkan; software "
                        "rendering works: Mesa's llvmpipe)")
    p.add_argument("--frame", type=args_.frame_index, metavar="N",
                   help="with --screenshot: the frame to show (a run's N-th control step; negative counts from "
                        "the end; default 0)")
    p.add_argument("--scene-only", action="store_true", help="with --screenshot: capture the 3D view only")
    p.add_argument("--window-size", default=DEFAULT_WINDOW, metavar="WxH",
                   help=f"with --screenshot: the viewer's size in points (default {DEFAULT_WINDOW})")
    p.add_argument("--force", action="store_true", help="replace an existing recording or screenshot")
    add_json_flag(p)
    p.set_defaults(func=run)


def _window(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"--window-size must be WIDTHxHEIGHT, e.g. {DEFAULT_WINDOW}; got {text!r}",
                         field="window-size") from None
    if not (200 <= w <= 4096 and 200 <= h <= 4096):
        raise UsageError(f"--window-size must be between 200x200 and 4096x4096; got {text!r}", field="window-size")
    return w, h


def _frame_time(times: Any, frame: int, frames: int, where: str) -> float:
    if not -frames <= frame < frames:
        raise UsageError(f"--frame {frame} is outside the recording's {frames} frames", path=where, field="frame")
    return float(times[frame])


def run(args: argparse.Namespace) -> int:
    if args.screenshot is None and (args.frame is not None or args.scene_only):
        raise UsageError("--frame and --scene-only go with --screenshot OUT.png")
    if args.screenshot is not None and args.screenshot.suffix.lower() != ".png":
        raise UsageError("--screenshot writes a PNG: name it *.png", path=str(args.screenshot))
    size = _window(args.window_size)
    from skillmotion_viewer.build import write_view
    from skillmotion_viewer.scene import RobotScene
    from skillmotion_viewer.sources import resolve

    t0 = time.monotonic()
    sources = [resolve(args.path, args.library)]
    if args.compare:
        sources.append(resolve(args.compare, args.library))
    stem = sources[0].stem if len(sources) == 1 else f"{sources[0].stem}_vs_{sources[1].stem}"
    if args.rrd is not None and args.rrd.suffix != ".rrd":
        raise UsageError("--rrd writes a Rerun recording: name it *.rrd", path=str(args.rrd))
    keep = args.screenshot is None or args.rrd is not None or args.spawn  # else only the PNG was asked for
    inputs = [Path(s.split("#", 1)[0]) for s in (args.path, args.compare) if s]
    if keep:
        check_output(args.rrd or Path.cwd() / f"{stem}.rrd", force=args.force, option="--rrd", inputs=inputs)
    if args.screenshot is not None:
        check_output(args.screenshot, force=args.force, option="--screenshot", inputs=inputs,
                     others=[args.rrd or Path.cwd() / f"{stem}.rrd"] if keep else [])
    with contextlib.ExitStack() as scratch:
        if keep:
            out = args.rrd or Path.cwd() / f"{stem}.rrd"
        else:
            out = Path(scratch.enter_context(tempfile.TemporaryDirectory(prefix="skillmotion-view-"))) / "view.rrd"
        result = write_view(out, sources, RobotScene(meshes=args.meshes))
        summary: dict[str, Any] = {**result.to_dict(), "meshes": args.meshes,
                                   "write_s": round(time.monotonic() - t0, 3), "screenshot": None}
        if not keep:
            summary["rrd"] = None  # rendered from a temporary recording, removed below
        if args.screenshot is not None:
            summary["screenshot"] = _screenshot(args, result, out, size)
    if args.spawn:
        from skillmotion_viewer.screenshot import rerun_executable

        subprocess.Popen([rerun_executable(), str(out)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    if args.json:
        print_json(summary)
        return EXIT_OK
    for s in summary["sources"]:
        where = f" under /{s['prefix'].strip('/')}" if s["prefix"] != "/" else ""
        print(f"{s['kind']} {s['name']}{where}: {s['frames']} {'steps' if s['kind'] == 'run' else 'frames'}, "
              f"{s['duration_s']:.2f} s  [{s['path']}]")
    if summary["rrd"] is not None:
        print(f"wrote {summary['rrd']} ({summary['entities']} entities) in {summary['write_s']:.2f} s; "
              f"open it with: rerun {summary['rrd']}")
    if summary["screenshot"]:
        sh = summary["screenshot"]
        print(f"screenshot {sh['png']}: {sh['width']}x{sh['height']}, frame {sh['frame']} ({sh['time_s']:.2f} s), "
              f"{sh['view']}, rendered in {sh['render_s']:.1f} s")
    return EXIT_OK


def _screenshot(args: argparse.Namespace, result: Any, rrd: Path, size: tuple[int, int]) -> dict[str, Any]:
    from skillmotion_viewer.build import COMPARE_OFFSET_M
    from skillmotion_viewer.screenshot import render

    first = result.logged[0]
    frame = 0 if args.frame is None else args.frame
    t = _frame_time(first.times, frame, first.frames, args.path)
    look = first.root_xy[frame]
    if len(result.logged) == 2:
        look = look + np.array([0.0, COMPARE_OFFSET_M / 2])  # between the two robots
    shot = render(rrd, args.screenshot, time_s=t, look_xy=look, size=size, scene_only=args.scene_only)
    return {"png": str(shot.path), "frame": frame % first.frames, "time_s": round(t, 4), "width": shot.width,
            "height": shot.height, "view": shot.view, "render_s": round(shot.wall_s, 3)}
