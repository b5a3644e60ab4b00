"""Default layouts stored in the recording, so ``rerun FILE.rrd`` opens ready to read.

Every layout: the 3D scene on the left (robot, ghost for runs, floor, foot contacts) over a
summary/log tab; plots on the right, on the ``time`` timeline (shared by assets and runs, so a
comparison lines up). The camera looks at the robot's first pose from its front-left, about 3 m
away and 1 m above the waist (``eye``; a screenshot moves it to the frame it shows). The key
joints (knees and hip pitches) are the ones whose motion tells a walk from a squat and whose
tracking decides whether the G1 stays up.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun.blueprint as rrb

from skillmotion_runner.logs.rerun_log import KEY_JOINTS
from skillmotion_viewer.recorder import TIME, Logged, part

XY = Sequence[float] | np.ndarray  # a point on the floor
EYE_OFFSET = np.array([2.0, -2.0, 1.0])  # m from the look target: front-left, slightly above
LOOK_HEIGHT = 0.55  # m: the G1's waist, so the whole robot is in frame


def _keys(logged: Logged) -> list[str]:
    return [j for j in KEY_JOINTS if j in logged.joint_names] or list(logged.joint_names[:4])


def eye(look_xy: XY) -> tuple[list[float], list[float]]:
    """(camera position, look target) for a robot standing at ``look_xy`` on the floor.

    Fixed, not ``tracking_entity``: rerun 0.41 keeps a tracked eye where it was when the time
    cursor moves (checked in the headless viewer), so it would promise more than it does.
    """
    target = np.array([look_xy[0], look_xy[1], LOOK_HEIGHT], dtype=np.float64)
    if not np.isfinite(target).all():
        target = np.array([0.0, 0.0, LOOK_HEIGHT])
    return (target + EYE_OFFSET).tolist(), target.tolist()


def _scene(prefixes: Sequence[str], look: XY, ghost: bool) -> rrb.Spatial3DView:
    contents = ["+ /floor"]
    for p in prefixes:
        contents += [f"+ {p}/robot/**", f"+ {p}/contacts/feet", f"+ {p}/root/path", f"+ {p}/segments/path",
                     f"+ {p}/events/fall"]
        if ghost:
            contents.append(f"+ {p}/reference/**")
    position, target = eye(look)
    return rrb.Spatial3DView(name="Scene", origin="/", contents=contents,
                             eye_controls=rrb.EyeControls3D(position=position, look_target=target))


def _time_panel() -> rrb.TimePanel:
    """The simplified time bar (play, scrub, current time), paused on the ``time`` timeline."""
    return rrb.TimePanel(timeline=TIME, play_state="paused", state="collapsed")


def _q_vs_ref(joints: list[str], title: str) -> rrb.Vertical:
    return rrb.Vertical(*(rrb.TimeSeriesView(name=j.removesuffix("_joint"), origin="/joints",
                                             contents=[f"/joints/q/{part(j)}", f"/joints/ref/{part(j)}"])
                          for j in joints), name=title)


def _run_views(logged: Logged) -> tuple[list[rrb.ContainerLike], rrb.Tabs]:
    keys = _keys(logged)
    knees = [j for j in keys if "knee" in j] or keys[:2]
    hips = [j for j in keys if j not in knees]
    tabs = [_q_vs_ref(knees, "Knees: q vs reference")] + ([_q_vs_ref(hips, "Hips: q vs reference")] if hips else [])
    right: list[rrb.ContainerLike] = [
        rrb.Tabs(*tabs, rrb.TimeSeriesView(name="All joints q", origin="/joints/q"),
                 rrb.TimeSeriesView(name="Torques", origin="/joints/torque")),
        rrb.TimeSeriesView(name="Tracking error", origin="/metrics",
                           contents=["/metrics/joint_error", "/metrics/joint_error_max", "/metrics/root_error_m"]),
        rrb.TimeSeriesView(name="Root height: robot vs reference", origin="/root",
                           contents=["/root/height", "/root/ref_height"]),
        rrb.TimeSeriesView(name="Torque |max| (N m)", origin="/metrics", contents=["/metrics/torque_abs_max"]),
    ]
    if len(logged.segment_kinds) > 1:
        right.append(rrb.TimeSeriesView(name="Segments", origin="/segments/kind"))
    info = rrb.Tabs(rrb.TextLogView(name="Events", origin="/events"),
                    rrb.TextDocumentView(name="Summary", origin="/summary"))
    return right, info


def _asset_views(logged: Logged) -> tuple[list[rrb.ContainerLike], rrb.Tabs]:
    keys = _keys(logged)
    right: list[rrb.ContainerLike] = [
        rrb.Tabs(rrb.TimeSeriesView(name="Key joints q", origin="/joints/q",
                                    contents=[f"/joints/q/{part(j)}" for j in keys]),
                 rrb.TimeSeriesView(name="All joints q", origin="/joints/q")),
        rrb.TimeSeriesView(name="Root height and velocity", origin="/root"),
        rrb.TimeSeriesView(name="Foot contacts and confidence", origin="/contacts",
                           contents=["/contacts/left", "/contacts/right", "/contacts/confidence/**"]),
    ]
    views: list[rrb.View] = [rrb.TextDocumentView(name="Summary", origin="/summary")]
    if logged.kind == "composed":
        right.append(rrb.TimeSeriesView(name="Segments and boundary d", origin="/",
                                        contents=["/segments/kind/**", "/boundaries/d", "/boundaries/delta"]))
        views.insert(0, rrb.TextLogView(name="Segments and boundaries", origin="/",
                                        contents=["/segments/log", "/boundaries/log"]))
    return right, rrb.Tabs(*views)


def single(logged: Logged, look: XY) -> rrb.Blueprint:
    """The layout of one asset, composed sequence or run."""
    run = logged.kind == "run"
    right, info = _run_views(logged) if run else _asset_views(logged)
    shares = [3.0] + [1.0] * (len(right) - 1) if run else [1.0] * len(right)
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(_scene([""], look, ghost=run), info, row_shares=[3, 1]),
                       rrb.Vertical(*right, row_shares=shares), column_shares=[3, 2]),
        _time_panel(),
        collapse_panels=True,
    )


def compare(a: Logged, b: Logged, look: XY) -> rrb.Blueprint:
    """Two sources side by side (``/a`` and ``/b``, b offset sideways) with their series overlaid."""
    keys = [j for j in _keys(a) if j in b.joint_names] or _keys(a)
    joints = [rrb.TimeSeriesView(name=j.removesuffix("_joint"), origin="/",
                                 contents=[f"/a/joints/q/{part(j)}", f"/b/joints/q/{part(j)}"]) for j in keys]
    right: list[rrb.ContainerLike] = [rrb.Vertical(*joints),
                   rrb.TimeSeriesView(name="Root height a vs b", origin="/",
                                      contents=["/a/root/height", "/b/root/height"])]
    runs = a.kind == "run" and b.kind == "run"
    if runs:
        right.append(rrb.TimeSeriesView(name="Tracking error a vs b", origin="/",
                                        contents=["/a/metrics/joint_error", "/b/metrics/joint_error"]))
    info = rrb.Tabs(*(v for side in ("a", "b") for v in (
        rrb.TextDocumentView(name=f"Summary {side}", origin=f"/{side}/summary"),
        *([rrb.TextLogView(name=f"Events {side}", origin=f"/{side}/events")] if runs else []))))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(_scene(["/a", "/b"], look, ghost=a.kind == "run" or b.kind == "run"), info,
                                    row_shares=[3, 1]),
                       rrb.Vertical(*right, row_shares=[3] + [1] * (len(right) - 1)), column_shares=[3, 2]),
        _time_panel(),
        collapse_panels=True,
    )
