"""Replanning from a measured state: the composer's start-state composition and the runner-facing adapter."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from skillmotion_composer.compose_from_state import START_SEGMENT, StartState, replan_labels
from skillmotion_composer.errors import CompositionError
from skillmotion_composer.library_source import SkillSource
from skillmotion_io import rotations
from skillmotion_io.library.store import Library
from skillmotion_io.motion.standing import make_standing_asset

REAL = {"walk": ["twist2/example_motions/0807_yanjie_walk_003.pkl"], "squat": ["gmt/motions/squat.pkl"],
        "dance": ["gmt/motions/dance_waltz.pkl"]}


@pytest.fixture(scope="module")
def library(labelled_library, tmp_path_factory):
    return labelled_library(tmp_path_factory.mktemp("replan") / "lib.skm-lib", REAL)


@pytest.fixture(scope="module")
def source(library) -> SkillSource:
    with Library(library) as lib:
        return SkillSource.from_library(lib)


def mid_walk_state(source: SkillSource) -> StartState:
    """Frame 40 of the walk, moved 1 m x 2 m and turned 0.7 rad, joints off by 0.05 rad."""
    w = source.clips["walk"][0]
    return StartState(joint_names=w.asset.trajectory.joint_names, joint_pos=w.q[40] + 0.05, joint_vel=w.qd[40],
                      root_pos=w.pos[40] + np.array([1.0, 2.0, 0.0]),
                      root_quat=rotations.quat_mul(rotations.yaw_quat(0.7), w.quat[40]), root_lin_vel=w.vel[40],
                      root_ang_vel=np.array([0.0, 0.0, 0.3]))


def test_the_remainder_starts_at_the_measured_pose_and_is_the_remaining_skills(source):
    state = mid_walk_state(source)
    composed = replan_labels(["walk", "squat", "dance"], source, state)
    traj = composed.asset.trajectory
    assert np.allclose(traj.joint_pos[0], state.joint_pos) and np.allclose(traj.root_pos[0], state.root_pos)
    assert np.allclose(traj.root_quat_wxyz()[0], state.root_quat)
    comp = composed.asset.semantic.provenance.composition
    assert [s.name for s in comp.segments if s.kind == "skill"] == ["walk", "squat", "dance"]
    assert comp.segments[0].name == START_SEGMENT and comp.segments[0].end_frame == 1
    assert [b.from_asset for b in comp.boundaries][0] == "replan/measured-state"
    assert [b.to_asset for b in comp.boundaries] == [c.id for lab in ("walk", "squat", "dance")
                                                     for c in source.clips[lab]]
    assert "replan/measured-state" not in composed.asset.semantic.provenance.parents
    # the seam out of the measured state starts with its velocities: the second frame moves on from it
    assert np.allclose((traj.joint_pos[1] - traj.joint_pos[0]) * traj.fps, state.joint_vel, atol=0.35)


def test_a_measured_state_far_from_every_entry_goes_through_a_standing_bridge(source):
    state = mid_walk_state(source)
    crouched = replace(state, root_pos=state.root_pos - np.array([0.0, 0.0, 0.25]))
    comp = replan_labels(["dance"], source, crouched).asset.semantic.provenance.composition
    assert comp.boundaries[0].d >= 4.8 and comp.boundaries[0].decision == "bridge"
    assert [s.kind for s in comp.segments] == ["seam", "seam", "bridge", "seam", "skill"]


def test_bad_replans_are_refused_with_the_field_named(source):
    state = mid_walk_state(source)
    with pytest.raises(CompositionError, match="empty"):
        replan_labels([], source, state)
    with pytest.raises(CompositionError) as err:
        replan_labels(["walk"], source, replace(state, joint_vel=np.full(3, np.nan)))
    assert err.value.field == "joint_vel"
    with pytest.raises(CompositionError, match="backflip"):
        replan_labels(["backflip"], source, state)


def test_the_adapter_replans_from_a_recovered_robot(library, twist2_policy):
    """A real state: a standing robot under LOCO, handed back; the runner gets a Reference."""
    from skillmotion.library_replanner import LibraryReplanner
    from skillmotion_runner.recovery.controllers.loco import RecoveryController
    from skillmotion_runner.recovery.state import Replanner
    from skillmotion_runner.reference import Reference
    from skillmotion_runner.routing import private_scene
    from skillmotion_runner.stepping import initial_state
    from skillmotion_runner.trackers.twist2 import TWIST2_SPEC

    scene = private_scene(TWIST2_SPEC)
    d = scene.new_data()
    initial_state(scene, d, Reference.of_asset(make_standing_asset()), np.random.default_rng(0), 0.0)
    controller = RecoveryController()
    controller.takeover(scene, d, 2.0, TWIST2_SPEC)
    assert controller.run().state == "stable"
    state = controller.hand_back()
    replanner: Replanner = LibraryReplanner.from_library(library)
    ref = replanner.replan(["squat", "walk"], state, name="after recovery")
    first = ref.at(0.0)
    assert np.allclose(first.joint_pos, state.joint_pos) and np.allclose(first.root_pos, state.root_pos)
    assert [s.name for s in ref.segments if s.kind == "skill"] == ["squat", "walk"]
    assert ref.name == "after recovery" and ref.segments[0].kind == "seam"


@pytest.fixture(scope="module")
def two_walks(labelled_library, tmp_path_factory) -> SkillSource:
    path = labelled_library(tmp_path_factory.mktemp("replan2") / "lib.skm-lib",
                            {"walk": ["twist2/example_motions/0807_yanjie_walk_003.pkl", "gmt/motions/walk_stand.pkl"]})
    with Library(path) as lib:
        return SkillSource.from_library(lib)


def test_a_retried_skill_avoids_the_asset_the_robot_fell_in_while_the_label_has_another(two_walks):
    state = mid_walk_state(two_walks)
    ids = {c.id for c in two_walks.clips["walk"]}
    assert len(ids) == 2

    def chosen(avoid: tuple[str, ...]) -> str:
        comp = replan_labels(["walk"], two_walks, state, avoid=avoid).asset.semantic.provenance.composition
        return comp.boundaries[0].to_asset

    first = chosen(())
    other = chosen((first,))
    assert other in ids and other != first
    assert chosen(tuple(ids)) == first  # avoiding every asset of the label avoids none


def test_the_interrupted_asset_and_the_spent_retry_are_read_from_the_reference(source):
    from skillmotion_runner.recovery.state import PlanProgress, interrupted_asset
    from skillmotion_runner.reference import Reference

    composed = replan_labels(["walk", "squat"], source, mid_walk_state(source))
    ref = Reference.of_asset(composed.asset)
    comp = composed.asset.semantic.provenance.composition
    assert ref.asset_ids == tuple(s.asset_id for s in comp.segments)
    squat = next(s for s in ref.segments if s.name == "squat")
    t_squat = (squat.start_frame + 5) / ref.fps
    assert interrupted_asset(ref, 0.0) == source.clips["walk"][0].id  # the seam in: the walk it leads to
    assert interrupted_asset(ref, t_squat) == source.clips["squat"][0].id
    progress = PlanProgress(["walk", "squat"])
    assert not progress.exhausted(ref, t_squat)
    assert progress.remaining(ref, t_squat) == ["squat"]  # retried once, on the replanned remainder ...
    retry = Reference.of_asset(replan_labels(["squat"], source, mid_walk_state(source)).asset)
    assert progress.exhausted(retry, retry.duration_s / 2)  # ... and then spent
    assert progress.remaining(retry, retry.duration_s / 2) == []  # interrupted again: skipped
