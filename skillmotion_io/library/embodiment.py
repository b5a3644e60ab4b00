"""Embodiment-level fields stored once per partition, not once per asset.

Every asset of a partition has the same joint names, body names and dtype (that is what
makes them share one), and in practice the same units and frames of reference. A format-0.3
library stores those trajectory fields once, in ``index/partitions/<pid>.json`` (written
when the partition is created, never changed), and each asset's stored metadata document
leaves out every field equal to the partition's. A field an asset lacks but the partition
has is listed under the document's ``trajectory["~absent"]``, so restoring is exact.
"""

from __future__ import annotations

from typing import Any

FIELDS = ("joint_names", "body_names", "dtype", "units", "contact_bodies", "quaternion_order", "world_frame",
          "root_lin_vel_frame", "root_ang_vel_frame")
ABSENT = "~absent"


def shared_fields(trajectory: dict[str, Any]) -> dict[str, Any]:
    """The embodiment record a partition takes from its first asset's trajectory metadata."""
    return {k: trajectory[k] for k in FIELDS if k in trajectory}


def strip(metadata: dict[str, Any], shared: dict[str, Any]) -> dict[str, Any]:
    """``metadata`` without the trajectory fields equal to the partition's (a shallow copy)."""
    traj = metadata["trajectory"]
    kept = {k: v for k, v in traj.items() if not (k in shared and shared[k] == v)}
    absent = [k for k in shared if k not in traj]
    if absent:
        kept[ABSENT] = absent
    return {**metadata, "trajectory": kept}


def restore(stored: dict[str, Any], shared: dict[str, Any]) -> dict[str, Any]:
    """The full metadata document back from its stored form (in place)."""
    traj = stored["trajectory"]
    absent = set(traj.pop(ABSENT, ()))
    for k, v in shared.items():
        if k not in traj and k not in absent:
            traj[k] = v
    return stored
