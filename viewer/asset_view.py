"""An asset (or a composed sequence) as a recording: robot, joint series, root, contacts, summary.

Entity layout, under the recorder's prefix (``a/``/``b/`` in a comparison):

* ``robot/<body>`` (Transform3D per frame) with static ``robot/<body>/geom_<i>`` meshes
* ``joints/q/<joint>``: joint positions (rad), one series per joint, named by the joint
* ``root/height`` (m), ``root/velocity/{x,y,z}`` (world, m/s), ``root/speed`` (planar, m/s),
  ``root/path`` (static line strip of the root over the floor)
* ``contacts/{left,right}`` (0/1), ``contacts/confidence/{left,right}`` and ``contacts/feet``
  (3D discs under the feet: green on the floor, grey in the air, larger when more certain)
* ``summary``: a static markdown document (id, label, rate, provenance)
* composed sequences add ``segments/...`` and ``boundaries/...`` (see ``composition_view``)

Timelines: ``time`` (duration, s = frame / fps) and ``frame`` (sequence).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from skillmotion_io.model.asset import SkillAsset
from skillmotion_runner.logs.rerun_style import Q_COLOR, cell, table
from skillmotion_viewer.composition_view import log_composition
from skillmotion_viewer.recorder import FRAME, Logged, Recorder, part, time_index
from skillmotion_viewer.scene import RobotScene, send_feet

PATH_RGBA = (200, 200, 200, 255)
ROOT_COLORS = {"height": (90, 200, 120), "x": (230, 90, 90), "y": (90, 200, 90), "z": (90, 130, 230),
               "speed": (240, 200, 60)}
CONTACT_COLORS = {"left": (230, 120, 30), "right": (60, 130, 230)}


def log_asset(rec: Recorder, asset: SkillAsset, scene: RobotScene) -> Logged:
    """Log every frame of ``asset`` columnar; composed assets also get their segment table."""
    traj = asset.trajectory
    T = traj.num_frames
    frames = np.arange(T)
    times = frames / float(traj.fps)
    idx = time_index(times, FRAME, frames)
    root = np.asarray(traj.root_pos, dtype=np.float64)
    poses = scene.body_poses(traj.joint_names, traj.joint_pos, root, traj.root_quat_wxyz())
    scene.log_figure(rec)
    scene.send_figure(rec, idx, poses)

    q = np.asarray(traj.joint_pos, dtype=np.float64)
    for j, name in enumerate(traj.joint_names):
        rec.scalars(f"joints/q/{part(name)}", idx, q[:, j], color=rec.accent_or(Q_COLOR), name=name)
    log_root(rec, idx, root, traj.root_lin_vel_world())
    contacts = np.asarray(traj.contacts, dtype=np.float64)
    confidence = np.asarray(traj.contact_confidence, dtype=np.float64)
    for k, side in enumerate(("left", "right")):
        rec.scalars(f"contacts/{side}", idx, contacts[:, k], color=CONTACT_COLORS[side], name=f"{side} contact")
        rec.scalars(f"contacts/confidence/{side}", idx, confidence[:, k], color=CONTACT_COLORS[side],
                    name=f"{side} confidence", width=1.0)
    send_feet(rec, "contacts/feet", idx, poses, contacts, confidence)

    comp = asset.semantic.provenance.composition
    kinds: tuple[str, ...] = ()
    if comp is not None:
        kinds = log_composition(rec, comp, times, root)
    else:
        rec.log("root/path", rr.LineStrips3D([_floor_path(root)], colors=[PATH_RGBA], radii=[0.01]), static=True)
    rec.log("summary", rr.TextDocument(asset_summary(asset), media_type=rr.MediaType.MARKDOWN), static=True)
    return Logged(kind="composed" if comp is not None else "asset", name=asset.id, frames=T, times=times,
                  index_timeline=FRAME, joint_names=tuple(traj.joint_names), root_xy=root[:, :2],
                  segment_kinds=kinds)


def log_root(rec: Recorder, idx: list[rr.TimeColumn], root_pos: np.ndarray, velocity: np.ndarray) -> None:
    """Root height, world velocity and planar speed: what tells a walk from a squat at a glance."""
    v = np.asarray(velocity, dtype=np.float64)
    rec.scalars("root/height", idx, root_pos[:, 2], color=rec.accent_or(ROOT_COLORS["height"]), name="root height")
    for k, axis in enumerate("xyz"):
        rec.scalars(f"root/velocity/{axis}", idx, v[:, k], color=ROOT_COLORS[axis], name=f"v{axis}", width=1.0)
    rec.scalars("root/speed", idx, np.linalg.norm(v[:, :2], axis=1), color=ROOT_COLORS["speed"], name="speed xy")


def _floor_path(root: np.ndarray) -> np.ndarray:
    path = np.asarray(root, dtype=np.float32).copy()
    path[:, 2] = 0.01
    return path[np.isfinite(path).all(axis=1)]


def asset_summary(asset: SkillAsset) -> str:
    traj, sem = asset.trajectory, asset.semantic
    prov = sem.provenance
    rows = {"id": asset.id, "label": sem.label, "aliases": ", ".join(sem.aliases) or None,
            "frames": traj.num_frames, "fps": float(traj.fps), "duration_s": round(traj.duration_s, 3),
            "joints": traj.num_joints, "embodiment": asset.execution.embodiment, "status": asset.status,
            "source_kind": prov.source_kind, "dataset": prov.dataset, "original_file": prov.original_file,
            "licence": prov.licence}
    parts = [f"# {cell(asset.id)}", table(rows)]
    comp = prov.composition
    if comp is not None:
        seg = ["| # | segment | kind | frames | asset |", "|---|---|---|---|---|"]
        seg += [f"| {i} | {cell(s.name)} | {s.kind} | {s.start_frame}–{s.end_frame} | {cell(s.asset_id)} |"
                for i, s in enumerate(comp.segments)]
        bnd = ["| # | from | to | d | decision | seam s |", "|---|---|---|---|---|---|"]
        bnd += [f"| {b.index} | {cell(b.from_asset)} @ {b.exit_frame} | {cell(b.to_asset)} @ {b.entry_frame} "
                f"| {b.d:.3f} | {b.decision} | {b.seam_s:.2f} |" for b in comp.boundaries]
        parts += [f"## Composition ({comp.method}: {' → '.join(comp.plan)})", "\n".join(seg), "## Boundaries",
                  "\n".join(bnd)]
    return "\n\n".join(parts)
