"""A run's MCAP log (written by ``skillmotion_runner.logs.mcap_log``) replayed as a recording.

The runner's own ``.rrd`` exists only when ``--rrd`` was asked for; the MCAP log is what every
kept run has, so the viewer rebuilds the scene from it. The log has no body poses, so both
the executed robot and the reference are recomputed by forward kinematics (the same model).

Entity layout, under the recorder's prefix:

* ``robot/<body>`` the executed robot (meshes), ``reference/<body>`` the reference as a ghost:
  the same meshes as a second instance, tinted by translucent blue body shapes
  (``skillmotion_runner.logs.rerun_figure``)
* ``joints/q/<joint>``, ``joints/ref/<joint>`` (rad), ``joints/torque/<joint>`` (N m)
* ``metrics/joint_error`` (mean |q - ref|, rad), ``metrics/joint_error_max``,
  ``metrics/root_error_m`` (planar), ``metrics/torque_abs_max``, ``metrics/segment``
* ``root/height``, ``root/ref_height``, ``root/velocity/{x,y,z}`` (finite differences),
  ``root/speed``; ``contacts/{left,right}`` and ``contacts/feet`` as for assets
* ``segments/kind/<kind>`` from the header's segment table and each step's segment index
* ``events`` (``TextLog``: a fall is an ERROR) and ``events/fall``, a red marker at the root
  from the moment of the fall
* ``summary``: header and result as a static markdown document

Timelines: ``time`` (duration, s) and ``step`` (sequence), as in the runner's recording.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from skillmotion_io.codecs.mcap_asset import is_run_log
from skillmotion_io.core.errors import ContainerError
from skillmotion_runner.logs.mcap_log import McapEpisode, read_episode_mcap
from skillmotion_runner.logs.rerun_style import EVENT_LEVELS, Q_COLOR, REF_COLOR, cell, is_scalar, table
from skillmotion_viewer.asset_view import CONTACT_COLORS, log_root
from skillmotion_viewer.composition_view import kind_color
from skillmotion_viewer.recorder import STEP, Logged, Recorder, part, time_index
from skillmotion_viewer.scene import RobotScene, send_feet

TORQUE_COLOR = (200, 90, 200)
METRIC_COLORS = {"joint_error": (230, 80, 60), "joint_error_max": (250, 160, 60), "root_error_m": (80, 170, 230),
                 "torque_abs_max": (200, 90, 200), "segment": (150, 150, 150)}
FALL_RGBA = (255, 40, 40, 255)


def is_run_mcap(path: Path | str) -> bool:
    """Whether ``path`` is a runner's episode log (vs an asset MCAP, which the codecs read).

    Decided by content, not name (``skillmotion_io.codecs.mcap_asset.is_run_log``: the runner's
    ``skillmotion.episode_header`` metadata comes first), the same test directory validation uses.
    """
    p = Path(path)
    return p.is_file() and p.suffix == ".mcap" and is_run_log(p)


def read_run(path: Path | str) -> McapEpisode:
    """The episode, or a coded error naming what is missing (a file cut before its first step)."""
    try:
        episode = read_episode_mcap(path)
    except ValueError as exc:
        raise ContainerError(str(exc), path=path) from exc
    if episode.header is None or not episode.steps:
        raise ContainerError("run log has no header or no steps (cut before the first step?)", path=path)
    return episode


def step_array(steps: list[dict[str, Any]], key: str, width: int) -> np.ndarray:
    """(N, width) float64 of one field of every step; JSON nulls (NaN when logged) become NaN again."""
    rows = [s.get(key) or [None] * width for s in steps]
    return np.array([[np.nan if v is None else v for v in r] for r in rows], dtype=np.float64).reshape(-1, width)


def log_run(rec: Recorder, episode: McapEpisode, scene: RobotScene, *, name: str | None = None) -> Logged:
    """Log the whole episode columnar: robot, ghost, joints, torques, metrics, events, summary."""
    header = episode.header or {}
    steps = episode.steps
    joints = tuple(header.get("joint_names") or ())
    J = len(joints)
    times = np.array([float(s["time"]) for s in steps])
    step_ids = np.array([int(s["step"]) for s in steps])
    idx = time_index(times, STEP, step_ids)
    q, ref_q, torque = step_array(steps, "q", J), step_array(steps, "ref_q", J), step_array(steps, "torque", J)
    root, root_quat = step_array(steps, "root_pos", 3), step_array(steps, "root_quat", 4)
    ref_root, ref_quat = step_array(steps, "ref_root_pos", 3), step_array(steps, "ref_root_quat", 4)
    contacts = step_array(steps, "contacts", 2)

    poses = scene.body_poses(joints, q, root, root_quat)
    scene.log_figure(rec, ghost=True)  # the ghost is drawn with the robot's meshes, not a copy of them
    scene.send_figure(rec, idx, poses, scene.body_poses(joints, ref_q, ref_root, ref_quat))

    for j, jn in enumerate(joints):
        rec.scalars(f"joints/q/{part(jn)}", idx, q[:, j], color=rec.accent_or(Q_COLOR), name=f"{jn} q")
        rec.scalars(f"joints/ref/{part(jn)}", idx, ref_q[:, j], color=REF_COLOR, name=f"{jn} ref", width=1.0)
        rec.scalars(f"joints/torque/{part(jn)}", idx, torque[:, j], color=TORQUE_COLOR, name=f"{jn} torque")

    err = np.abs(q - ref_q)
    with np.errstate(all="ignore"):
        metrics = {
            "joint_error": err.mean(axis=1) if J else np.zeros(len(steps)),
            "joint_error_max": err.max(axis=1) if J else np.zeros(len(steps)),
            "root_error_m": np.linalg.norm(root[:, :2] - ref_root[:, :2], axis=1),
            "torque_abs_max": np.abs(torque).max(axis=1) if J else np.zeros(len(steps)),
            "segment": np.array([float(s.get("segment", 0)) for s in steps]),
        }
    for key, values in metrics.items():
        color = rec.accent_or(METRIC_COLORS[key]) if key == "joint_error" else METRIC_COLORS[key]
        rec.scalars(f"metrics/{key}", idx, values, color=color, name=key.replace("_", " "))

    velocity = np.gradient(root, times, axis=0) if len(steps) > 1 else np.zeros_like(root)
    log_root(rec, idx, root, velocity)
    rec.scalars("root/ref_height", idx, ref_root[:, 2], color=REF_COLOR, name="reference height", width=1.0)
    for k, side in enumerate(("left", "right")):
        rec.scalars(f"contacts/{side}", idx, contacts[:, k], color=CONTACT_COLORS[side], name=f"{side} contact")
    send_feet(rec, "contacts/feet", idx, poses, contacts)

    kinds = _log_segments(rec, idx, header, steps)
    _log_events(rec, episode.events, times, step_ids, root)
    rec.log("summary", rr.TextDocument(run_summary(episode), media_type=rr.MediaType.MARKDOWN), static=True)
    return Logged(kind="run", name=name or str(header.get("asset", "run")), frames=len(steps), times=times,
                  index_timeline=STEP, joint_names=joints, root_xy=root[:, :2], segment_kinds=kinds)


def _log_segments(rec: Recorder, idx: list[rr.TimeColumn], header: dict[str, Any],
                  steps: list[dict[str, Any]]) -> tuple[str, ...]:
    segments = header.get("segments") or []
    seg_of_step = np.array([int(s.get("segment", 0)) for s in steps])
    kinds = []
    for kind in dict.fromkeys(s.get("kind", "skill") for s in segments):
        members = [i for i, s in enumerate(segments) if s.get("kind") == kind]
        rec.scalars(f"segments/kind/{part(kind)}", idx, np.isin(seg_of_step, members).astype(np.float64),
                    color=kind_color(kind), name=kind)
        kinds.append(kind)
    return tuple(kinds)


def _log_events(rec: Recorder, events: list[dict[str, Any]], times: np.ndarray, step_ids: np.ndarray,
                root: np.ndarray) -> None:
    if not events:
        return
    at = np.clip(np.searchsorted(times, [float(e["time"]) - 1e-9 for e in events]), 0, len(times) - 1)
    eidx = time_index(np.array([float(e["time"]) for e in events]), STEP, step_ids[at])
    rec.send("events", eidx, rr.TextLog.columns(
        text=[f"{e['kind']}: {e.get('text', '')}" for e in events],
        level=[EVENT_LEVELS.get(e["kind"], "INFO") for e in events]))
    falls = [i for i, e in enumerate(events) if e["kind"] in ("fall", "physics_failure")]
    if falls:
        i = falls[0]
        p = np.nan_to_num(root[at[i]]).astype(np.float32)
        rec.send("events/fall", time_index(np.array([float(events[i]["time"])]), STEP, step_ids[at[[i]]]),
                 rr.Points3D.columns(positions=p[None], colors=[FALL_RGBA], radii=[0.08],
                                     labels=[f"{events[i]['kind']} at {float(events[i]['time']):.2f} s"]))


def run_summary(episode: McapEpisode) -> str:
    header = episode.header or {}
    parts = [f"# Run: {cell(header.get('asset'))} · {cell(header.get('tracker'))} · seed {cell(header.get('seed'))}"]
    h = {k: v for k, v in header.items() if is_scalar(v)}
    h["joints"] = len(header.get("joint_names") or ())
    h["steps logged"] = len(episode.steps)
    parts += ["## Header", table(h)]
    s = episode.summary
    if s is None:
        parts += ["*The run did not close (killed, or still running): no result.*"
                  + (" The file is cut short." if episode.truncated else "")]
        return "\n\n".join(parts)
    outcome = "completed" if s.get("success") else f"**FELL** at {cell(s.get('fall_time'))} s ({cell(s.get('fall_cause'))})"
    parts += [f"**Outcome:** {outcome}", "## Result", table({k: v for k, v in s.items() if is_scalar(v)})]
    if s.get("segments"):
        rows = ["| segment | kind | completed | mean joint error |", "|---|---|---|---|"]
        rows += [f"| {cell(x.get('name'))} | {cell(x.get('kind'))} | {x.get('completed')} "
                 f"| {cell(x.get('mean_joint_error'))} |" for x in s["segments"]]
        parts += ["## Segments", "\n".join(rows)]
    if episode.events:
        rows = ["| time s | event | text |", "|---|---|---|"]
        rows += [f"| {float(e['time']):.2f} | {e['kind']} | {cell(e.get('text'))} |" for e in episode.events]
        parts += ["## Events", "\n".join(rows)]
    return "\n\n".join(parts)
