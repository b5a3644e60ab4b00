"""The admission gate: admit, repair tiny limit violations, quarantine the rest, with evidence."""

from __future__ import annotations

import numpy as np

from skillmotion_io.ingest.admission import admit
from skillmotion_io.model import compute_boundaries
from skillmotion_io.motion.build import make_trajectory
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


def test_slightly_off_quaternions_and_stale_velocities_are_repaired_then_revalidated(walk):
    import numpy as np

    from skillmotion_io.ingest.admission import admit

    t = walk.trajectory
    bad = t.with_arrays(joint_vel=np.asarray(t.joint_vel) * 2.0, root_quat=np.asarray(t.root_quat) * 1.01)
    out = admit(walk.replace(trajectory=bad))
    assert out.status == "repaired"
    checks = {e.check: e for e in out.execution.admission.evidence}
    assert checks["quaternion_normalisation"].codes == ("SKM304",)
    assert checks["velocity_rederivation"].codes == ("SKM501",)
    assert checks["format_validation"].result == "pass"
    assert np.allclose(np.linalg.norm(out.trajectory.root_quat, axis=1), 1.0)
    assert np.allclose(out.trajectory.joint_vel, t.joint_vel)


def test_garbage_quaternions_are_quarantined_not_repaired(walk):
    import numpy as np

    from skillmotion_io.ingest.admission import admit

    bad = walk.trajectory.with_arrays(root_quat=np.asarray(walk.trajectory.root_quat) * 1.5)
    out = admit(walk.replace(trajectory=bad))
    assert out.status == "quarantined" and out.execution.admission.reasons[0].startswith("SKM304")
