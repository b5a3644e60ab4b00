"""Validation rules beyond the conformance vectors: tolerances, options, real data."""

from __future__ import annotations

import numpy as np

from skillmotion_io.build import make_trajectory
from skillmotion_io.converters import get_converter
from skillmotion_io.model import compute_boundaries
from skillmotion_io.normalize import normalize_clip
from skillmotion_io.validation import validate_asset
from skillmotion_io.validation.validator import ValidationOptions


def _with_joint_vel(asset, joint_vel):
    return asset.replace(trajectory=asset.trajectory.with_arrays(joint_vel=joint_vel))


def test_one_sided_differences_pass_but_wrong_velocities_fail(walk):
    q = walk.trajectory.joint_pos
    fwd = np.vstack([np.diff(q, axis=0), np.diff(q, axis=0)[-1:]]) * walk.trajectory.fps
    assert validate_asset(_with_joint_vel(walk, fwd)).codes == []
    assert validate_asset(_with_joint_vel(walk, np.zeros_like(q))).codes == ["SKM501"]
    assert "SKM501" in validate_asset(_with_joint_vel(walk, np.degrees(walk.trajectory.joint_vel))).codes
    assert validate_asset(_with_joint_vel(walk, 0.6 * walk.trajectory.joint_vel)).codes == ["SKM501"]
    shuffled = walk.trajectory.joint_vel[:, ::-1]
    assert validate_asset(_with_joint_vel(walk, shuffled)).codes == ["SKM501"]


def test_select_and_strict(walk):
    fps50 = walk.replace(trajectory=walk.trajectory.with_arrays(fps=50.0))  # also breaks velocities
    report = validate_asset(fps50)
    assert set(report.codes) >= {"SKM307", "SKM501"}
    only3 = validate_asset(fps50, ValidationOptions(select=("SKM3",)))
    assert only3.codes == ["SKM307"]
    assert only3.is_valid() and not only3.is_valid(strict=True)


def test_joint_limit_tolerance(wave):
    t = wave.trajectory
    j = t.joint_names.index("left_knee_joint")
    q = np.array(t.joint_pos)
    q[:, j] = 2.8798 + 0.0005  # numerical noise above the limit is tolerated
    near = make_trajectory(fps=30.0, joint_names=t.joint_names, joint_pos=q, root_pos=t.root_pos,
                           root_quat_wxyz=t.root_quat_wxyz(), contacts=t.contacts)
    assert validate_asset(wave.replace(trajectory=near, boundary=compute_boundaries(near))).codes == []
    q[:, j] = 2.8798 + 0.01
    over = make_trajectory(fps=30.0, joint_names=t.joint_names, joint_pos=q, root_pos=t.root_pos,
                           root_quat_wxyz=t.root_quat_wxyz(), contacts=t.contacts)
    report = validate_asset(wave.replace(trajectory=over, boundary=compute_boundaries(over)))
    assert report.codes == ["SKM403"]
    assert report.findings[0].measured["joint"] == "left_knee_joint"


def test_real_unitree_csv_clips_convert_to_valid_assets(shared_motions):
    converter = get_converter("unitree-csv")
    csvs = sorted((shared_motions / "g1_moves").glob("*/*/retarget/*.csv"))[:5]
    assert csvs
    for path in csvs:
        [clip] = converter.read(path)
        assert clip.fps == 60.0  # from the dataset's manifest.json
        asset = normalize_clip(clip, dataset="g1_moves", licence="CC-BY-4.0", converter=converter.format_id,
                               converter_version=converter.version)
        assert asset.trajectory.fps == 30.0
        assert abs(asset.trajectory.num_frames - (clip.joint_pos.shape[0] - 1) / 2 - 1) <= 1
        assert np.allclose(asset.trajectory.root_pos[0, :2], 0.0)
        assert validate_asset(asset).findings == [], path.name
        # the resampled joints reproduce the source at the shared instants (every other source frame)
        assert np.allclose(asset.trajectory.joint_pos[:, :], clip.joint_pos[::2][: asset.trajectory.num_frames])
