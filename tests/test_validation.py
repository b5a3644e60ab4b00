"""Validation rules beyond the conformance vectors: tolerances, options, real data."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from skillmotion_io.converters import get_converter
from skillmotion_io.model import Admission, Evidence, compute_boundaries
from skillmotion_io.motion.build import make_trajectory
from skillmotion_io.motion.normalize import normalize_clip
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
    # the metadata still restates the old rate and duration (SKM309, SKM310): a prefix leaves them out
    assert set(validate_asset(fps50, ValidationOptions(select=("SKM3",))).codes) == {"SKM307", "SKM309", "SKM310"}
    only3 = validate_asset(fps50, ValidationOptions(select=("SKM307",)))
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



_DROP = object()  # remove the member


def _with_evidence(asset, result="pass", check="physical_trackability", **measured):
    """``asset`` admitted with one evidence entry of ``check`` that measured ``measured``."""
    ev = Evidence(check=check, result=result, tool="skillmotion.runner/twist2", tool_version="0.1.0",
                  time="2026-01-01T00:00:00Z", measured=measured)
    return asset.replace(execution=replace(asset.execution, admission=Admission(status="admitted", evidence=(ev,))))


def test_physical_trackability_evidence(wave):
    """SPEC.md section 7.1: the fields composers rank by are checked (SKM512-SKM514)."""
    T = wave.trajectory.num_frames
    gate = {"tracker": "twist2", "start_frame": 0, "mean_joint_error": 0.0901, "peak_joint_error": 0.2691,
            "fall_time": None, "fall_cause": None, "clip_duration_s": 3.0, "checked_exit_frames": [T - 1]}

    def codes(result="pass", **change):
        m = {k: v for k, v in {**gate, **change}.items() if v is not _DROP}
        return validate_asset(_with_evidence(wave, result, **m)).codes

    assert codes() == []  # what the admission gate writes
    assert codes(start_frame=_DROP, peak_joint_error=_DROP) == []  # what it wrote before (both optional)
    assert codes(peak_joint_error=0.0901) == []  # equal is fine
    assert codes(peak_joint_error=0.0901 - 1e-9) == []  # a mean of equal values may exceed their peak by rounding
    assert codes(start_frame=_DROP, start_frames=[0, T - 1]) == []
    assert codes(start_frame=3.0) == []  # an integer as JSON Schema counts it
    assert codes("fail", mean_joint_error=None, peak_joint_error=None, fall_time=0.0, fall_cause="diverged") == []
    assert codes("skip", mean_joint_error=_DROP, peak_joint_error=_DROP) == []  # did not run: nothing measured

    assert codes(tracker=_DROP) == ["SKM512"]
    assert codes(tracker="") == ["SKM512"]
    assert codes(tracker=7) == ["SKM512"]
    assert codes(mean_joint_error=_DROP) == ["SKM512"]  # required when the rollout ran
    assert codes("warn", mean_joint_error=None) == ["SKM512"]  # only a fail without a control step may lack it
    assert codes(mean_joint_error=True) == ["SKM512"]
    assert codes(mean_joint_error="0.09") == ["SKM512"]
    assert codes(peak_joint_error=-0.1) == ["SKM512"]
    assert codes(fall_time=-1.0) == ["SKM512"]
    assert codes(fall_cause=3) == ["SKM512"]
    assert codes(start_frame=2.5) == ["SKM512"]
    assert codes(start_frames=[0]) == ["SKM512"]  # at most one of start_frame and start_frames
    assert codes(start_frame=_DROP, start_frames=[]) == ["SKM512"]
    assert codes(checked_exit_frames=T - 1) == ["SKM512"]

    assert codes(peak_joint_error=0.05) == ["SKM513"]
    assert codes(start_frame=-1) == ["SKM514"]
    assert codes(start_frame=T) == ["SKM514"]
    assert codes(start_frame=_DROP, start_frames=[0, T]) == ["SKM514"]
    assert codes(checked_exit_frames=[T]) == ["SKM514"]

    assert codes(latest_feasible_exit_frame=T - 1) == []  # this tracker's own exits
    assert codes("warn", checked_exit_frames=[T - 1, T - 16], latest_feasible_exit_frame=T - 16) == []
    assert codes("warn", latest_feasible_exit_frame=None) == []  # no exit survived
    assert codes(latest_feasible_exit_frame=T - 2) == ["SKM512"]  # not a frame the check tried
    assert codes(latest_feasible_exit_frame="last") == ["SKM512"]
    assert codes(latest_feasible_exit_frame=T) == ["SKM514"]

    report = validate_asset(_with_evidence(wave, **{**gate, "tracker": None, "mean_joint_error": -1}))
    assert sorted(f.field for f in report.findings) == ["execution.admission.evidence[0].measured.mean_joint_error",
                                                        "execution.admission.evidence[0].measured.tracker"]
    # other checks' measured objects are free-form
    assert validate_asset(_with_evidence(wave, check="rollout_outcome", tracker=1, start_frame=-5)).codes == []
