"""GMR-style motion pickle (TWIST2's reference format): a plain pickle of numpy arrays.

``{fps, root_pos (T, 3), root_rot (T, 4, x,y,z,w), dof_pos (T, 29), local_body_pos (T, B, 3),
link_body_list (B names)}``, the keys :class:`skillmotion_io.converters.pkl_formats.GmrPklConverter`
reads. ``local_body_pos`` is each body's position in the pelvis frame, as in TWIST2's files,
for the bodies of the mjlab G1.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from skillmotion_io.atomic import write_bytes_atomic
from skillmotion_io.exporters.base import COMMON_DROPS
from skillmotion_io.exporters.sampling import SampledExporter, SampledMotion
from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.rotations import from_wxyz, quat_rotate_inverse

PROTOCOL = 4  # readable by every Python 3 the field's tools run on


class GmrPklExporter(SampledExporter):
    format_id = "gmr-pkl"
    description = ("GMR-style PKL: fps (float), root_pos, root_rot (x,y,z,w), dof_pos (T, 29), local_body_pos "
                   "(T, 30, 3: bodies in the pelvis frame, mjlab G1 bodies), link_body_list; the asset's own "
                   "rate (30 Hz) unless --fps")
    suffix = ".pkl"
    drops = (*COMMON_DROPS, "velocities (readers derive them)", "body orientations and velocities",
             "GMR's extra links (toes, head, IMU, hands): link_body_list names the bodies written")

    def write_motion(self, asset: SkillAsset, m: SampledMotion, path: Path) -> tuple[Path, ...]:
        bodies = m.body_states(velocities=False)
        root_q = np.broadcast_to(m.root_quat_wxyz[:, None, :], bodies.pos.shape[:2] + (4,))
        local = quat_rotate_inverse(root_q, bodies.pos - m.root_pos[:, None, :])
        doc = {"fps": float(m.fps), "root_pos": m.root_pos.copy(), "root_rot": from_wxyz(m.root_quat_wxyz, "xyzw"),
               "dof_pos": m.joint_pos.copy(), "local_body_pos": local.astype(np.float32),
               "link_body_list": list(bodies.names)}
        write_bytes_atomic(path, pickle.dumps(doc, protocol=PROTOCOL))
        return ()
