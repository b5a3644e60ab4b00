"""How a run's Rerun recording looks: colours, the floor, event levels, summary tables and the layout.

The logger (``rerun_log``) and the viewer draw with these, so a recording and a replay of
the same run look alike. A default blueprint (3D scene, q-vs-reference plots of the knees
and hip pitches, tracking error, events and summary) travels in every file, so opening it
needs no layout work.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from skillmotion_runner.records import EpisodeHeader

GHOST_RGBA = (0.35, 0.65, 1.0, 0.3)  # translucent blue: distinct from the robot's grey/black
FLOOR_HALF_SIZE = (10.0, 10.0, 0.005)  # m; thin box whose top face is the z = 0 floor plane
FLOOR_RGBA = (0.55, 0.55, 0.55, 1.0)
KEY_JOINTS = ("left_hip_pitch_joint", "left_knee_joint", "right_hip_pitch_joint", "right_knee_joint")
Q_COLOR = (230, 120, 30)
REF_COLOR = (60, 130, 230)

# Event kinds that mean the episode went wrong; everything else is informational.
EVENT_LEVELS = {"fall": "ERROR", "physics_failure": "ERROR", "end": "INFO", "seam": "INFO",
                "segment_start": "INFO"}


def rgba8(rgba: Sequence[float]) -> np.ndarray:
    """An RGBA colour in [0, 1] as the uint8 Rerun takes."""
    return np.clip(np.round(np.asarray(rgba, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)


def part(name: str) -> str:
    """``name`` as one part of an entity path (joint and body names may hold any character)."""
    return rr.escape_entity_path_part(name)


def cell(value: Any) -> str:
    """One value as a markdown table cell."""
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    return str(value).replace("|", "\\|").replace("\n", " ")


def table(rows: dict[str, Any]) -> str:
    """A two-column markdown table (field, value)."""
    lines = ["| field | value |", "|---|---|"]
    lines += [f"| {k} | {cell(v)} |" for k, v in rows.items()]
    return "\n".join(lines)


def is_scalar(value: Any) -> bool:
    """Whether ``value`` goes in a summary table (lists and mappings do not)."""
    return value is None or isinstance(value, str | int | float | bool)


def default_blueprint(header: EpisodeHeader) -> rrb.Blueprint:
    """Scene on the left; q vs reference of the key joints, tracking error on the right.

    The key joints are the knees and hip pitches (the joints whose tracking decides whether a G1
    stays up); a model without them gets its first four joints instead.
    """
    keys = [j for j in KEY_JOINTS if j in header.joint_names] or list(header.joint_names[:4])
    joint_views = [
        rrb.TimeSeriesView(name=j.removesuffix("_joint"), origin="/joints",
                           contents=[f"/joints/q/{part(j)}", f"/joints/ref/{part(j)}"])
        for j in keys
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="Scene", origin="/",
                                  contents=["+ /robot/**", "+ /reference/**", "+ /floor"]),
                rrb.Tabs(rrb.TextLogView(name="Events", origin="/events"),
                         rrb.TextDocumentView(name="Summary", origin="/summary")),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                *joint_views,
                rrb.TimeSeriesView(name="Tracking error", origin="/metrics",
                                   contents=["/metrics/joint_error", "/metrics/root_error_m"]),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="time"),
    )
