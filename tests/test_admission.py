"""The admission gate: admit, repair tiny limit violations, quarantine the rest, with evidence."""

from __future__ import annotations

import numpy as np

from skillmotion_io.admission import admit
from skillmotion_io.build import make_trajectory
from skillmotion_io.model import compute_boundaries
from skillmotion_io.validation import validate_asset


def _knee_at(asset, value):
    t = asset.trajectory
    q = np.array(t.joint_pos)
    q[:, t.joint_names.index("left_knee_joint")] = value  # held there: no velocity spike
    traj = make_trajectory(fps=t.fps, joint_names=t.joint_names, joint_pos=q, root_pos=t.root_pos,
                           root_quat_wxyz=t.root_quat_wxyz(), contacts=t.contacts)
    return asset.replace(trajectory=traj, boundary=compute_boundaries(traj))


def test_valid_asset_is_admitted_with_evidence(wave):
    out = admit(wave)
    assert out.status == "admitted" and not out.execution.admission.reasons
    [ev] = out.execution.admission.evidence
    assert ev.check == "format_validation" and ev.result == "pass"


def test_tiny_limit_violation_is_repaired_and_revalidated(wave):
    bad = _knee_at(wave, 2.8798 + 0.02)
    assert validate_asset(bad).codes == ["SKM403"]
    out = admit(bad)
    assert out.status == "repaired"
    repair, check = out.execution.admission.evidence
    assert repair.check == "joint_limit_repair" and repair.measured["values_clipped"] == len(wave.trajectory.joint_pos)
    assert repair.measured["joints"] == ["left_knee_joint"]
    assert check.result == "pass"
    assert validate_asset(out).findings == []
    assert out.trajectory.joint_pos.max() <= 2.8798


def test_large_violation_is_quarantined_with_reasons(wave):
    out = admit(_knee_at(wave, 3.2))
    assert out.status == "quarantined"
    assert out.execution.admission.reasons[0].startswith("SKM403")
    assert out.execution.admission.evidence[0].result == "fail"
