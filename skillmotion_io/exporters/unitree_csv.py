"""Unitree's retarget CSV: no header, root x,y,z, root quaternion x,y,z,w, 29 joint angles per row.

The layout :class:`skillmotion_io.converters.unitree_csv.UnitreeCsvConverter` reads (and
mjlab's ``csv_to_npz`` and Unitree's tools take). The file stores no rate: Unitree's LAFAN1
retargets are 30 Hz and g1_moves 60 Hz, so the exporter writes one of those and records it
in a sidecar ``NAME.json`` (``{"fps": N, "label": ..., "aliases": [...]}``), which the converter reads,
so a round trip through a folder keeps the rate and the label.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from skillmotion_io.atomic import write_bytes_atomic
from skillmotion_io.exporters.base import COMMON_DROPS
from skillmotion_io.exporters.sampling import SampledExporter, SampledMotion
from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.rotations import from_wxyz

DECIMALS = 8  # 5e-9 m or rad of rounding; Unitree's own files carry 6


class UnitreeCsvExporter(SampledExporter):
    format_id = "unitree-csv"
    description = ("Unitree retarget CSV: no header, 36 columns (root x,y,z; root quaternion x,y,z,w; 29 joints "
                   "in the G1 order), 8 decimals; 30 Hz (Unitree's LAFAN1 retargets) unless --fps 60 "
                   "(g1_moves); the rate, label and aliases go to a sidecar NAME.json, {\"fps\": N, \"label\": ...}")
    suffix = ".csv"
    default_fps = 30.0
    rates = (30.0, 60.0)
    drops = (*(d for d in COMMON_DROPS if d != "labels and aliases"), "velocities (readers derive them)", "body states", "the frame rate inside the file "
             "(written to the sidecar NAME.json instead)")

    sidecar_suffixes = (".json",)

    def write_motion(self, asset: SkillAsset, m: SampledMotion, path: Path) -> tuple[Path, ...]:
        rows = np.concatenate([m.root_pos, from_wxyz(m.root_quat_wxyz, "xyzw"), m.joint_pos], axis=1)
        buf = io.StringIO()
        np.savetxt(buf, rows, delimiter=",", fmt=f"%.{DECIMALS}f")
        sidecar = path.with_suffix(".json")
        write_bytes_atomic(path, buf.getvalue().encode())
        side = {"fps": m.fps, "label": asset.semantic.label, "aliases": list(asset.semantic.aliases)}
        write_bytes_atomic(sidecar, (json.dumps(side) + "\n").encode())
        return (sidecar,)
