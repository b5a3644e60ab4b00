"""RL-policy rollouts as SkillMotion assets (skillmotion_sources.rl_policy): the holosoma LOCO policy under command schedules.

Each rollout here is 1-3 s of simulation (about 50x real time), so the file runs in seconds.
"""

from __future__ import annotations

import json
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from skillmotion_io import rotations
from skillmotion_io.validation.validator import validate_asset
from skillmotion_runner.trackers.base import Tracker
from skillmotion_sources.rl_policy import (
    DEFAULT_SET,
    Command,
    CommandReference,
    CommandSchedule,
    PolicySource,
    admit_rollout,
    cached_source,
    convert_rollouts,
    describe,
    kind_of,
    load_rollout_set,
    rollout,
)

DEFAULT_POSE = np.zeros(29)


@pytest.fixture(scope="module")
def loco():
    from skillmotion_io.core.errors import AssetError

    try:
        return cached_source("holosoma-loco")
    except AssetError as exc:
        pytest.skip(f"holosoma LOCO policy not available: {exc}")


@pytest.fixture(scope="module")
def stand(loco):
    return rollout(CommandSchedule.of(Command(2.0)), seed=3, source=loco, name="stand-test")


@pytest.fixture(scope="module")
def forward(loco):
    return rollout(CommandSchedule.of(Command(3.0, vx=0.5)), seed=4, source=loco, name="forward-test")


def _yaw(asset):
    return np.unwrap(rotations.yaw(asset.trajectory.root_quat_wxyz()))


def test_standing_rollout_is_a_valid_asset_with_exact_contacts(loco, stand):
    traj = stand.trajectory
    assert validate_asset(stand).is_valid()
    assert traj.fps == 30.0 and traj.num_frames == 61
    contacts, confidence = np.asarray(traj.contacts), np.asarray(traj.contact_confidence)
    assert (confidence == 1.0).all()
    assert (contacts.sum(axis=1) == 2).mean() > 0.9
    # the pelvis stays at the default pose's standing height (feet on the floor)
    from skillmotion_runner.execute import initial_state
    from skillmotion_runner.scene import build_scene

    scene = build_scene(loco.spec.scene_config())
    d = scene.new_data()
    initial_state(scene, d, CommandReference(CommandSchedule.of(Command(1.0)), np.array(loco.spec.default_pose), 1.0),
                  np.random.default_rng(0), 0.0)
    z = np.asarray(traj.root_pos)[:, 2]
    assert np.abs(z - d.qpos[2]).max() < 0.015
    assert stand.semantic.label == "stand" and stand.id == "rl/holosoma-loco/stand-test"
    prov = stand.semantic.provenance
    assert prov.source_kind == "rl_policy" and prov.converter == "skillmotion.rl_policy"
    assert prov.dataset == "holosoma-loco" and prov.original_file == "ppo_g1_29dof.onnx"
    from skillmotion_io.assets.manager import sha256_of

    assert prov.original_sha256 == sha256_of(loco.policy_file)
    details = prov.details
    assert details["seed"] == 3 and details["control_rate_hz"] == 50 and details["fell"] is False
    assert details["command_schedule"] == [{"start_s": 0.0, "duration_s": 2.0, "vx": 0.0, "vy": 0.0, "yaw_rate": 0.0}]
    # the simulated floor is z = 0: the levelling fit agrees to a few mm and is not applied
    assert abs(details["ground_levelling"]["offset_mean_m"]) < 0.003
    assert not details["ground_levelling"]["applied"]


def test_forward_walk_moves_forward_and_alternates_feet(forward):
    pos = np.asarray(forward.trajectory.root_pos)
    assert 0.6 < pos[-1, 0] - pos[0, 0] < 1.6  # LOCO achieves ~0.4 m/s of a 0.5 m/s command
    assert np.abs(_yaw(forward)).max() < 0.3
    c = np.asarray(forward.trajectory.contacts)
    left_only, right_only = (c[:, 0] == 1) & (c[:, 1] == 0), (c[:, 0] == 0) & (c[:, 1] == 1)
    assert left_only.mean() > 0.15 and right_only.mean() > 0.15
    single = np.where(left_only, 0, np.where(right_only, 1, -1))
    single = single[single >= 0]
    assert np.count_nonzero(np.diff(single)) >= 3  # several steps, each foot in turn
    assert forward.semantic.label == "walk forward"
    assert forward.semantic.attributes.motion_type == "locomotion"
    achieved = forward.semantic.provenance.details["achieved"]
    assert 0.25 < achieved["vx"] < 0.5


def test_turn_in_place_turns(loco):
    asset = rollout(CommandSchedule.of(Command(3.0, yaw_rate=0.8)), seed=5, source=loco, name="turn-test")
    yaw = _yaw(asset)
    assert yaw[-1] - yaw[0] > 1.0
    pos = np.asarray(asset.trajectory.root_pos)
    assert np.linalg.norm(pos[-1, :2] - pos[0, :2]) < 0.4
    assert asset.semantic.label == "turn left"


def test_same_seed_same_rollout(loco, stand):
    schedule = CommandSchedule.of(Command(2.0))
    again = rollout(schedule, seed=3, source=loco, name="stand-test")
    assert np.array_equal(np.asarray(again.trajectory.joint_pos), np.asarray(stand.trajectory.joint_pos))
    assert np.array_equal(np.asarray(again.trajectory.root_pos), np.asarray(stand.trajectory.root_pos))
    other = rollout(schedule, seed=4, source=loco)
    assert not np.array_equal(np.asarray(other.trajectory.joint_pos), np.asarray(stand.trajectory.joint_pos))


def test_command_reference_carries_the_schedule_to_trackers_unchanged():
    from skillmotion_runner.trackers.declarative import TermContext, TermSpec
    from skillmotion_runner.trackers.holosoma import HolosomaLocoTracker

    schedule = CommandSchedule.of(Command(1.0, vx=0.5, vy=-0.2), Command(1.0, yaw_rate=-0.7), stand_start_s=0.5)
    ref = CommandReference(schedule, DEFAULT_POSE, 0.75, offset_s=0.1)
    loco_view = SimpleNamespace(reference=ref)  # HolosomaLocoTracker.command reads only self.reference
    for t, want in ((0.05, (0, 0, 0)), (0.3, (0, 0, 0)), (0.7, (0.5, -0.2, 0)), (1.9, (0, 0, -0.7))):
        assert np.array_equal(HolosomaLocoTracker.command(loco_view, t), np.array(want, dtype=float))
    ctx = TermContext(0.7, None, ref, DEFAULT_POSE, DEFAULT_POSE)  # a declarative spec's view
    assert np.allclose(TermSpec("ref_root_lin_vel_local_xy").value(ctx), [0.5, -0.2])
    ctx.t = 1.9
    assert np.allclose(TermSpec("ref_yaw_rate_local").value(ctx), [-0.7])
    assert TermSpec("ref_root_height").value(ctx)[0] == 0.75


def test_labels_follow_the_command():
    def label(*pieces, **kw):
        return describe(CommandSchedule.of(*pieces, **kw))[0]

    assert label(Command(2.0)) == "stand"
    assert label(Command(4, vx=0.2)) == "walk forward slow"
    assert label(Command(4, vx=0.8)) == "walk forward fast"
    assert label(Command(4, vx=-0.4)) == "walk backward"
    assert label(Command(4, vy=0.3)) == "side step left"
    assert label(Command(4, yaw_rate=-0.5)) == "turn right"
    assert label(Command(4, vx=0.4, yaw_rate=-0.5)) == "turn right while walking"
    assert label(Command(2, vx=0.4), Command(2, yaw_rate=0.8)) == "walk forward into turn left"
    _, aliases, tags = describe(CommandSchedule.of(Command(4, vx=0.5), stand_start_s=1, stand_end_s=1))
    assert "start and stop" in aliases and {"starts_standing", "ends_standing"} <= set(tags)


class _LimpPolicy(Tracker):
    """A user policy through the PolicySource interface: holds the default pose with 2 % of LOCO's gains."""

    def __init__(self, spec):
        self.spec = spec

    def reset(self, reference, proprio):
        self.target = np.array(self.spec.default_pose)

    def act(self, t, proprio):
        return self.target, np.zeros_like(self.target)


def test_a_fall_is_recorded_and_quarantined_by_the_gate(loco, stand):
    assert admit_rollout(stand).status == "admitted"
    spec = replace(loco.spec, name="limp", kp=tuple(0.02 * np.array(loco.spec.kp)),
                   kd=tuple(0.02 * np.array(loco.spec.kd)))
    source = PolicySource(policy=_LimpPolicy(spec), policy_file=loco.policy_file, dataset="limp")
    fallen = rollout(CommandSchedule.of(Command(3.0)), seed=0, source=source, name="limp")
    details = fallen.semantic.provenance.details
    assert details["fell"] and details["fall_time_s"] < 1.0 and fallen.trajectory.duration_s < 2.0
    gated = admit_rollout(fallen)
    assert gated.status == "quarantined"
    assert any(r.startswith("the policy fell") for r in gated.execution.admission.reasons)
    assert [e.result for e in gated.execution.admission.evidence if e.check == "rollout_outcome"] == ["fail"]


def _small_set(tmp_path, rollouts):
    path = tmp_path / "set.json"
    path.write_text(json.dumps({"format": "skillmotion.rollout-set", "version": 1, "policy": "holosoma-loco",
                                "rollouts": rollouts}))
    return path


SMALL = [
    {"name": "stand", "seed": 1, "commands": [{"duration_s": 1.5}]},
    {"name": "fwd", "seed": 2, "stand_start_s": 0.5, "commands": [{"duration_s": 1.5, "vx": 0.4}], "stand_end_s": 0.5},
    {"name": "turn", "seed": 3, "commands": [{"duration_s": 2.0, "yaw_rate": -0.6}]},
]


def test_convert_rollouts_admits_into_a_library(loco, tmp_path):
    from skillmotion_io.library.store import Library

    lib_path = tmp_path / "lib.skm-lib"
    report = convert_rollouts(_small_set(tmp_path, SMALL), lib_path)
    doc = report.to_dict()
    assert (doc["rollouts"], doc["admitted"], doc["quarantined"], doc["failed"]) == (3, 3, 0, 0)
    with Library(lib_path) as lib:
        assert sorted(lib.ids()) == ["rl/holosoma-loco/fwd", "rl/holosoma-loco/stand", "rl/holosoma-loco/turn"]
        for asset in lib:
            assert asset.semantic.provenance.source_kind == "rl_policy"
            assert asset.status == "admitted"
            checks = [e.check for e in asset.execution.admission.evidence]
            assert "format_validation" in checks and "rollout_outcome" in checks
        assert lib.get("rl/holosoma-loco/turn").semantic.label == "turn right"


def test_cli_runs_a_set(loco, tmp_path, capsys):
    from skillmotion_io.cli.main import main

    lib_path = tmp_path / "cli.skm-lib"
    code = main(["rollout", "-o", str(lib_path), "--set", str(_small_set(tmp_path, SMALL)), "--only", "st*",
                 "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["admitted"] == 1 and doc["assets"][0]["id"] == "rl/holosoma-loco/stand"
    assert (lib_path / "rollout_report.json").is_file()
    assert main(["rollout", "-o", str(lib_path), "--set", str(_small_set(tmp_path, SMALL)), "--only", "nope"]) == 2


def test_the_fixed_loco_set_covers_the_kinds():
    raw = json.loads(DEFAULT_SET.read_text())["rollouts"]
    names = [r["name"] for r in raw]
    assert len(names) >= 50 and len(set(names)) == len(names)
    assert len({r["seed"] for r in raw}) == len(raw)
    rset = load_rollout_set()
    assert rset.policy == "holosoma-loco" and len(rset.rollouts) == len(raw)
    kinds = set()
    for r in rset.rollouts:
        assert 4.0 <= r.schedule.duration_s <= 8.0, r.name
        kinds |= {kind_of(p) for p in r.schedule.timeline}
        if r.schedule.stand_start_s > 0 and r.schedule.stand_end_s > 0 and any(p.moving for p in r.schedule.pieces):
            kinds.add("start_stop")
        for p in r.schedule.pieces:
            if kind_of(p) in ("sideways", "turn_in_place"):
                kinds.add(f"{kind_of(p)}_{'left' if p.vy + p.yaw_rate > 0 else 'right'}")
    assert {"stand", "forward", "backward", "sideways_left", "sideways_right", "turn_in_place_left",
            "turn_in_place_right", "turn_while_walking", "start_stop"} <= kinds
    forward_speeds = {p.vx for r in rset.rollouts for p in r.schedule.pieces if kind_of(p) == "forward"}
    assert min(forward_speeds) <= 0.2 and max(forward_speeds) >= 0.8
