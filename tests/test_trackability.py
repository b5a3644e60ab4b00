"""The admission gate's physical check: execute the asset, then leave it into standing."""

from __future__ import annotations

from pathlib import Path

from skillmotion_io.ingest.admission import admit, load_trackability_check
from skillmotion_io.library.store import Library
from skillmotion_io.motion.standing import append_exit_to_standing, quintic, standing_joint_pos
from skillmotion_io.motion.synthetic import generated_clip
from skillmotion_runner.trackability import ExitCheckConfig, ExitTrackabilityCheck


def test_quintic_blend_has_zero_velocity_at_both_ends():
    s = quintic(__import__("numpy").linspace(0, 1, 101))
    assert s[0] == 0 and s[-1] == 1
    assert abs(s[1] - s[0]) < 1e-4 and abs(s[-1] - s[-2]) < 1e-4


def test_exit_to_standing_ends_in_the_profiles_home_pose(walk):
    traj, start = append_exit_to_standing(walk.trajectory, "unitree_g1_29dof", transition_s=0.5, stand_s=1.0)
    assert start == walk.trajectory.num_frames
    assert traj.num_frames == walk.trajectory.num_frames + 15 + 30
    import numpy as np

    assert np.allclose(traj.joint_pos[-1], standing_joint_pos("unitree_g1_29dof", traj.joint_names))
    assert np.allclose(traj.root_pos[-1, :2], walk.trajectory.root_pos[-1, :2])
    assert np.allclose(traj.joint_pos[:start], walk.trajectory.joint_pos)


def test_a_clip_that_survives_only_because_it_stops_gets_an_infeasible_exit():
    # the PD baseline stands for about a second before it falls: a 0.6 s clip passes alone, its exit does not
    short = generated_clip("wave", seconds=0.6, seed=3)
    check = ExitTrackabilityCheck(ExitCheckConfig(tracker="pd", earlier_exits=2))
    result = check(short)
    assert result.evidence.result == "warn"
    assert result.exit_feasibility is not None and result.exit_feasibility.feasible is False
    assert result.exit_feasibility.latest_feasible_frame is None
    checked = result.exit_feasibility.checked_frames
    assert checked[0] == short.trajectory.num_frames - 1 and len(checked) == 2 and checked[1] < checked[0]
    assert result.evidence.measured["exit_falls_after_clip_s"] > 0
    assert "latest_feasible_exit_frame" in result.evidence.measured  # the tracker's own exits, in its entry
    assert result.evidence.measured["latest_feasible_exit_frame"] is None
    admitted = admit(short, trackability=check)
    assert admitted.status == "admitted"  # the skill itself is executable; only splicing out of it is not
    assert admitted.boundary.exit.feasibility == result.exit_feasibility


def test_a_clip_the_tracker_cannot_follow_is_quarantined(walk):
    check = ExitTrackabilityCheck(ExitCheckConfig(tracker="pd"))
    admitted = admit(walk, trackability=check)  # 3 s: pd falls within it
    assert admitted.status == "quarantined"
    assert any("not trackable" in r for r in admitted.execution.admission.reasons)


def test_twist2_check_is_registered_and_records_feasibility_in_the_library(walk, twist2_policy, tmp_path: Path):
    check = load_trackability_check("twist2")
    admitted = admit(walk, trackability=check)
    feas = admitted.boundary.exit.feasibility
    assert feas is not None and feas.tracker == "twist2"
    evidence = [e for e in admitted.execution.admission.evidence if e.check == "physical_trackability"]
    assert evidence and evidence[0].result in ("pass", "warn", "fail")
    with Library(tmp_path / "lib.skm-lib", mode="a") as lib:
        lib.add(admitted)
    with Library(tmp_path / "lib.skm-lib") as lib:
        assert lib.get(walk.id).boundary.exit.feasibility == feas


def test_several_trackers_each_record_evidence_and_only_all_failing_quarantines(walk):
    pd = ExitTrackabilityCheck(ExitCheckConfig(tracker="pd"))
    kinematic = ExitTrackabilityCheck(ExitCheckConfig(tracker="kinematic"))
    admitted = admit(walk, trackability=(pd, kinematic))  # pd falls within the 3 s walk; a replay does not
    entries = [e for e in admitted.execution.admission.evidence if e.check == "physical_trackability"]
    assert [(e.measured["tracker"], e.result) for e in entries] == [("pd", "fail"), ("kinematic", "pass")]
    last = walk.trajectory.num_frames - 1  # a pass survived leaving at the last frame; a fail never got there
    assert [e.measured.get("latest_feasible_exit_frame", "-") for e in entries] == ["-", last]
    assert admitted.status == "admitted"
    assert admitted.boundary.exit.feasibility is not None
    assert admitted.boundary.exit.feasibility.tracker == "kinematic"  # the first tracker that gave one
    assert admit(walk, trackability=(pd, pd)).status == "quarantined"


def test_check_tracking_names_several_registered_trackers():
    from skillmotion_io.core.errors import UsageError
    from skillmotion_io.ingest.admission import load_trackability_checks, trackability_names

    assert trackability_names("twist2, holosoma-loco,twist2") == ("twist2", "holosoma-loco")
    checks = load_trackability_checks("twist2,holosoma-wbt-ppo,holosoma-loco")
    assert [c.config.tracker for c in checks] == ["twist2", "holosoma-wbt-ppo", "holosoma-loco"]
    import pytest

    with pytest.raises(UsageError, match="no trackability check 'gmt'"):
        load_trackability_checks("twist2,gmt")
    with pytest.raises(UsageError, match="empty tracker name"):
        trackability_names("twist2,")
