"""Write one recording for one source, or two side by side, with its default blueprint.

The ``.rrd`` is written under a temporary name and renamed when complete, so a failed view
never leaves a half file where a previous good one was.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from skillmotion_runner.logs.rerun_log import release_orphaned_streams, send_blueprint
from skillmotion_viewer import blueprints
from skillmotion_viewer.asset_view import log_asset
from skillmotion_viewer.recorder import Logged, Recorder
from skillmotion_viewer.run_view import log_run, step_array
from skillmotion_viewer.scene import RobotScene, log_world
from skillmotion_viewer.sources import Source

APPLICATION_ID = "skillmotion"
COMPARE_OFFSET_M = 1.5  # b stands this far to a's left (+y), so the two robots never overlap
A_COLOR, B_COLOR = (230, 120, 30), (40, 190, 170)  # a's series orange, b's teal, in every overlaid plot


@dataclass(frozen=True)
class ViewResult:
    path: Path
    logged: tuple[Logged, ...]
    entities: int
    prefixes: tuple[str, ...]
    sources: tuple[Source, ...] = field(default=())

    def to_dict(self) -> dict:
        return {"rrd": str(self.path), "entities": self.entities,
                "sources": [{"path": s.where, "kind": lg.kind, "name": lg.name, "frames": lg.frames,
                             "duration_s": round(float(lg.times[-1] - lg.times[0]), 4) if lg.frames else 0.0,
                             "index_timeline": lg.index_timeline, "prefix": p or "/"}
                            for s, lg, p in zip(self.sources, self.logged, self.prefixes)]}


def _root_xy(source: Source) -> np.ndarray:
    if source.asset is not None:
        return np.asarray(source.asset.trajectory.root_pos, dtype=np.float64)[:, :2]
    steps = source.episode.steps if source.episode is not None else []
    # the robot's and the reference's paths: the floor must hold both
    return np.concatenate([step_array(steps, "root_pos", 3)[:, :2], step_array(steps, "ref_root_pos", 3)[:, :2]])


def _log(rec: Recorder, source: Source, scene: RobotScene) -> Logged:
    if source.episode is not None:
        return log_run(rec, source.episode, scene)
    assert source.asset is not None
    return log_asset(rec, source.asset, scene)


def _log_all(root: Recorder, sources: Sequence[Source],
             scene: RobotScene) -> tuple[tuple[Logged, ...], tuple[str, ...], rrb.Blueprint, str]:
    """Log the sources and the world; returns what was logged, the prefixes, the layout and a name."""
    xys = [_root_xy(s) for s in sources]
    start = xys[0][0] if len(xys[0]) else np.zeros(2)  # the camera looks at the first pose
    if len(sources) == 1:
        one = _log(root, sources[0], scene)
        log_world(root, xys[0])
        return (one,), ("",), blueprints.single(one, start), f"{one.kind}: {one.name}"
    root.log("b", rr.Transform3D(translation=[0.0, COMPARE_OFFSET_M, 0.0]), static=True)
    a = _log(root.child("a", accent=A_COLOR), sources[0], scene)
    b = _log(root.child("b", accent=B_COLOR), sources[1], scene)
    log_world(root, np.concatenate([xys[0], xys[1] + np.array([0.0, COMPARE_OFFSET_M])]))
    look = start + np.array([0.0, COMPARE_OFFSET_M / 2])  # between the two robots
    return (a, b), ("a", "b"), blueprints.compare(a, b, look), f"compare: {a.name} | {b.name}"


def write_view(out: Path, sources: Sequence[Source], scene: RobotScene | None = None) -> ViewResult:
    """One source at the root of the recording, or two under ``/a`` and ``/b``."""
    if not 1 <= len(sources) <= 2:
        raise ValueError("write_view shows one source or compares two")
    scene = scene or RobotScene()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{uuid.uuid4().hex[:8]}.tmp")
    stream = rr.RecordingStream(APPLICATION_ID, recording_id=str(uuid.uuid4()))
    stream.save(tmp)
    try:
        root = Recorder(stream)
        logged, prefixes, bp, name = _log_all(root, sources, scene)
        stream.send_recording_name(name)
        send_blueprint(stream, bp)
        stream.flush()
    except BaseException:
        stream.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    stream.disconnect()
    entities = len(root.entities)
    del root, stream
    release_orphaned_streams()  # the SDK keeps a dropped stream's threads and data until asked
    os.replace(tmp, out)
    return ViewResult(path=out, logged=logged, entities=entities, prefixes=prefixes,
                      sources=tuple(sources))
