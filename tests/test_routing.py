"""Tracker-aware routing: per-skill trackers chosen from execution evidence, recorded in the segment
table, and executed by a routed tracker that hands over inside transitions.

On real clips converted with evidence for three trackers (gmt walk_stand and squat; measured:
TWIST2 follows both best, mean joint error 0.057 and 0.063 rad; holosoma-loco walks better than
holosoma-wbt-ppo, 0.127 against 0.133 rad, and wbt squats better than loco, 0.159 against 0.225).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from skillmotion_composer.api import compose_labels
from skillmotion_composer.config import DEFAULT_CONFIG, RoutingConfig
from skillmotion_composer.library_source import SkillSource
from skillmotion_io import rotations
from skillmotion_io.cli.main import main
from skillmotion_io.library.store import Library
from skillmotion_io.model.composition import Composition, CompositionSegment
from skillmotion_runner.records import Segment
from skillmotion_runner.reference import Reference
from skillmotion_runner.routing import (
    RoutedTracker,
    RoutingError,
    apply_spec,
    private_scene,
    segment_trackers,
    switch_schedule,
)
from skillmotion_runner.scene import build_scene
from skillmotion_runner.trackers import make_tracker

CLIPS = ("gmt/motions/walk_stand.pkl", "gmt/motions/squat.pkl")
TRACKERS = ("twist2", "holosoma-wbt-ppo", "holosoma-loco")
WALK, SQUAT = "gmt/walk_stand.pkl", "gmt/squat.pkl"


@pytest.fixture(scope="module")
def library(shared_motions, twist2_policy, tmp_path_factory) -> Path:
    lib = tmp_path_factory.mktemp("routing") / "lib.skm-lib"
    assert main(["convert", *(str(shared_motions / c) for c in CLIPS), "-o", str(lib), "--workers", "1",
                 "--check-tracking", ",".join(TRACKERS)]) == 0
    return lib


def _compose(library: Path, trackers: tuple[str, ...], plan: tuple[str, ...] = ("walk", "squat")):
    cfg = replace(DEFAULT_CONFIG, tracker=trackers[0], routing=RoutingConfig(trackers=trackers))
    with Library(library) as lib:
        source = SkillSource.from_library(lib, set(plan))
    return compose_labels(list(plan), source, config=cfg).asset


def _skill_trackers(asset) -> dict[str, str | None]:
    return {s.asset_id: s.tracker for s in asset.semantic.provenance.composition.segments if s.kind == "skill"}


@pytest.mark.slow
def test_the_gate_records_evidence_per_tracker(library):
    with Library(library) as lib:
        for aid in (WALK, SQUAT):
            entries = [e for e in lib.get(aid).execution.admission.evidence if e.check == "physical_trackability"]
            assert [e.measured["tracker"] for e in entries] == list(TRACKERS)
            assert all(e.result in ("pass", "warn", "fail") and e.tool == f"skillmotion.runner/{e.measured['tracker']}"
                       for e in entries)


def test_each_skill_goes_to_its_best_evidenced_tracker(library):
    # offered all three, TWIST2's evidence is the best on both clips
    routed = _compose(library, TRACKERS)
    assert _skill_trackers(routed) == {WALK: "twist2", SQUAT: "twist2"}
    # without TWIST2: loco for the walk, wbt for the squat, whichever order they are offered in
    for offered in (("holosoma-loco", "holosoma-wbt-ppo"), ("holosoma-wbt-ppo", "holosoma-loco")):
        asset = _compose(library, offered)
        assert _skill_trackers(asset) == {WALK: "holosoma-loco", SQUAT: "holosoma-wbt-ppo"}
        comp = asset.semantic.provenance.composition
        seam = next(s for s in comp.segments if s.kind != "skill")
        assert seam.tracker == "holosoma-wbt-ppo"  # a transition carries the incoming skill's tracker
        assert comp.boundaries[0].tracker == "holosoma-wbt-ppo"  # the successor was ranked by its tracker
        assert comp.config["routing"] == {"trackers": list(offered)}


def test_routing_is_deterministic_and_ties_go_to_the_order_given(library):
    a = _compose(library, ("holosoma-loco", "holosoma-wbt-ppo"))
    b = _compose(library, ("holosoma-loco", "holosoma-wbt-ppo"))
    assert a.semantic.provenance.composition.to_dict() == b.semantic.provenance.composition.to_dict()
    assert np.array_equal(a.trajectory.joint_pos, b.trajectory.joint_pos)
    # no evidence for either: both pay the same missing-evidence penalty, the first named wins
    assert set(_skill_trackers(_compose(library, ("holosoma-wbt-fastsac", "pd"))).values()) == {"holosoma-wbt-fastsac"}
    assert set(_skill_trackers(_compose(library, ("pd", "holosoma-wbt-fastsac"))).values()) == {"pd"}
    # evidence beats none: an unproven tracker named first does not take a skill from a proven one
    assert _skill_trackers(_compose(library, ("pd", "twist2"))) == {WALK: "twist2", SQUAT: "twist2"}


def test_without_routing_the_segment_table_names_no_tracker(library):
    with Library(library) as lib:
        source = SkillSource.from_library(lib, {"walk", "squat"})
    asset = compose_labels(["walk", "squat"], source).asset
    comp = asset.semantic.provenance.composition
    assert all(s.tracker is None for s in comp.segments) and "routing" not in comp.config
    assert all("tracker" not in s for s in comp.to_dict()["segments"])


def test_the_segment_table_round_trips_through_a_file_and_validates(library, tmp_path):
    from skillmotion_io.codecs import write_asset
    from skillmotion_io.io import read_asset
    from skillmotion_io.validation.validator import validate_asset

    asset = _compose(library, ("holosoma-loco", "holosoma-wbt-ppo"))
    write_asset(asset, tmp_path / "routed.skm.zip")
    back = read_asset(tmp_path / "routed.skm.zip")
    assert back.semantic.provenance.composition == asset.semantic.provenance.composition
    assert segment_trackers(back) == ("holosoma-loco", "holosoma-wbt-ppo", "holosoma-wbt-ppo")
    assert validate_asset(back).is_valid()
    doc = back.semantic.provenance.composition.to_dict()
    doc["segments"][0]["tracker"] = ""
    bad = back.replace(semantic=replace(back.semantic, provenance=replace(
        back.semantic.provenance, composition=Composition.from_dict(doc))))
    assert "SKM201" in {f.code for f in validate_asset(bad).findings}


def test_compose_cli_routes_and_prints_the_trackers(library, capsys):
    capsys.readouterr()
    assert main(["compose", "--plan", "walk,squat", "-L", str(library), "--trackers",
                 "holosoma-loco,holosoma-wbt-ppo", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [s.get("tracker") for s in doc["composition"]["segments"]] == \
        ["holosoma-loco", "holosoma-wbt-ppo", "holosoma-wbt-ppo"]
    assert main(["compose", "--plan", "walk,squat", "-L", str(library), "--trackers", "twist2,gmt"]) == 2
    assert "unknown tracker 'gmt'" in capsys.readouterr().err
    # --run executes a composition routed between two trackers routed: each skill by its own, one hand-over
    assert main(["compose", "--plan", "walk,squat", "-L", str(library), "--trackers",
                 "holosoma-loco,holosoma-wbt-ppo", "--run", "--json", "--mcap", str(library.parent / "r.mcap")]) in (0, 1)
    run = json.loads(capsys.readouterr().out)["run"]
    assert "error" not in run, run
    assert run["routing"]["segment_trackers"] == ["holosoma-loco", "holosoma-wbt-ppo", "holosoma-wbt-ppo"]
    assert [(s["from_tracker"], s["to_tracker"]) for s in run["routing"]["switches"]] == \
        [("holosoma-loco", "holosoma-wbt-ppo")]


# ------------------------------------------------------------------ runner side
def test_apply_spec_gives_a_compiled_scene_another_trackers_physics():
    twist2, wbt = make_tracker("twist2").spec, make_tracker("holosoma-wbt-ppo").spec
    scene = private_scene(twist2)
    assert scene.model is not build_scene(twist2.scene_config()).model  # the shared compiled one stays as it was
    apply_spec(scene.model, wbt)
    ref = build_scene(wbt.scene_config()).model
    m = scene.model
    for field in ("actuator_gainprm", "actuator_biasprm", "actuator_forcerange", "dof_armature", "dof_invweight0"):
        assert np.allclose(getattr(m, field), getattr(ref, field), rtol=1e-12, atol=1e-12), field
    assert m.opt.timestep == ref.opt.timestep == 0.005
    assert build_scene(twist2.scene_config()).model.opt.timestep == 0.001
    # and it simulates the same: one control step of each from the same pushed state
    d1, d2 = mujoco.MjData(m), mujoco.MjData(ref)
    for d, model in ((d1, m), (d2, ref)):
        d.qpos[2] = 0.8
        d.qvel[6:] = 0.3
        d.ctrl[:] = 0.1
        mujoco.mj_step(model, d, nstep=wbt.decimation)
    assert np.allclose(d1.qpos, d2.qpos, atol=1e-9) and np.allclose(d1.qvel, d2.qvel, atol=1e-7)


def test_switch_schedule_hands_over_inside_transitions():
    segs = (Segment(name="walk", kind="skill", start_frame=0, end_frame=60),
            Segment(name="seam into standing", kind="seam", start_frame=60, end_frame=75),
            Segment(name="standing bridge", kind="bridge", start_frame=75, end_frame=105),
            Segment(name="seam into squat", kind="seam", start_frame=105, end_frame=120),
            Segment(name="squat", kind="skill", start_frame=120, end_frame=180),
            Segment(name="seam into wave", kind="seam", start_frame=180, end_frame=190),
            Segment(name="wave", kind="skill", start_frame=190, end_frame=250),
            Segment(name="wave", kind="skill", start_frame=250, end_frame=300))
    trackers = ("holosoma-loco", "twist2", "twist2", "twist2", "twist2", "holosoma-wbt-ppo", "holosoma-wbt-ppo",
                "twist2")
    sched = switch_schedule(segs, trackers, 30.0, 0.02)
    # at the standing bridge's start; in the seam's middle; with no transition, at the skill's first frame
    assert [(s.frame, s.segment, s.from_tracker, s.to_tracker) for s in sched] == [
        (75, 2, "holosoma-loco", "twist2"), (185, 5, "twist2", "holosoma-wbt-ppo"),
        (250, 7, "holosoma-wbt-ppo", "twist2")]
    assert [s.step for s in sched] == [125, 309, 417]  # the first control step at or after the frame
    assert all(abs(s.time_s - s.step * 0.02) < 1e-9 for s in sched)


def test_a_routed_composition_runs_with_hand_over_and_warm_start(library):
    from skillmotion_runner.episode_config import EpisodeConfig
    from skillmotion_runner.stepping import Episode

    asset = _compose(library, ("holosoma-loco", "holosoma-wbt-ppo"))
    reference = Reference.of_asset(asset)
    routed = RoutedTracker.for_asset(asset, reference)
    assert len(routed.schedule) == 1
    sw = routed.schedule[0]
    seam = reference.segments[1]
    assert (sw.from_tracker, sw.to_tracker) == ("holosoma-loco", "holosoma-wbt-ppo")
    assert seam.kind == "seam" and seam.start_frame < sw.frame < seam.end_frame and sw.segment == 1
    assert routed.spec_at(sw.step - 1).name == "holosoma-loco" and routed.spec_at(sw.step).name == "holosoma-wbt-ppo"

    ep = Episode(reference, routed.spec, EpisodeConfig(), scene=private_scene(routed.spec))
    routed.reset(reference, ep.proprio)
    events = []
    while not ep.done:
        event = routed.on_switch(ep.k, ep.proprio, ep.model)
        if event is not None:
            ep.spec = routed.spec
            events.append(event)
            incoming = routed.trackers["holosoma-wbt-ppo"]
            # warm start: the incoming tracker starts from now, its last action cleared and its yaw
            # anchors taken from the robot and the reference at the hand-over time
            assert incoming.step == 0 and not incoming.last_action.any()
            now = reference.at(sw.time_s)
            assert incoming.reference.at(0.0).frame == now.frame
            assert np.isclose(incoming.robot_yaw0, float(rotations.yaw(ep.proprio.torso_quat)))
            assert ep.model.opt.timestep == 0.005
        ep.apply(*routed.act(ep.t, ep.proprio))
        if ep.needs_physics:
            ep.physics()
        ep.after_physics()
    assert [(e.kind, round(e.time, 6)) for e in events] == [("tracker_switch", round(sw.time_s, 6))]
    assert ep.fall is None and ep.failure is None, (ep.fall, ep.failure)
    assert ep.k == ep.n_steps


def test_a_segment_naming_an_unavailable_tracker_is_refused_with_skm803(library):
    asset = _compose(library, ("holosoma-loco", "holosoma-wbt-ppo"))
    comp = asset.semantic.provenance.composition
    segs = (replace(comp.segments[0], tracker="gmt-v9"),) + comp.segments[1:]
    bad = asset.replace(semantic=replace(asset.semantic, provenance=replace(
        asset.semantic.provenance, composition=replace(comp, segments=segs))))
    with pytest.raises(RoutingError) as info:
        RoutedTracker.for_asset(bad)
    assert info.value.code == "SKM803" and "gmt-v9" in info.value.message and "segment 0" in info.value.message
    assert info.value.field == "semantic.provenance.composition.segments.0.tracker"


def _wave_routed(first: str, second: str):
    """A 3 s synthetic wave as a routed composition: ``first`` for its first 1.5 s, a seam, ``second``."""
    from skillmotion_io.motion.synthetic import generated_clip

    clip = generated_clip("wave", seconds=3.0, seed=1, created="2026-01-01T00:00:00Z")
    T = clip.trajectory.num_frames
    segments = (CompositionSegment(name="a", kind="skill", start_frame=0, end_frame=45, tracker=first),
                CompositionSegment(name="seam", kind="seam", start_frame=45, end_frame=60, tracker=second),
                CompositionSegment(name="b", kind="skill", start_frame=60, end_frame=T, tracker=second))
    comp = Composition(method="choreo", plan=("a", "b"), segments=segments, boundaries=())
    return clip.replace(semantic=replace(clip.semantic, provenance=replace(
        clip.semantic.provenance, source_kind="composed", composition=comp)))


def test_a_warm_started_twist2_builds_its_observation_from_now(twist2_policy):
    from skillmotion_runner.stepping import initial_state, proprio_of

    asset = _wave_routed("holosoma-loco", "twist2")
    reference = Reference.of_asset(asset)
    routed = RoutedTracker.for_asset(asset, reference)
    sw = routed.schedule[0]
    assert sw.frame == 52 and sw.to_tracker == "twist2"  # the seam's middle
    scene = private_scene(routed.spec)
    d = scene.new_data()
    initial_state(scene, d, reference, np.random.default_rng(0), 0.0)
    proprio = proprio_of(scene, d)
    routed.reset(reference, proprio)
    with pytest.raises(RuntimeError, match="call on_switch"):
        routed.act(sw.time_s, proprio)
    assert routed.on_switch(sw.step - 1, proprio, scene.model) is None
    assert routed.on_switch(sw.step, proprio, scene.model) is not None
    assert scene.model.opt.timestep == 0.001 and routed.spec.decimation == 20
    twist2 = routed.trackers["twist2"]
    obs, current = twist2.observation(0.0, proprio)
    assert obs.shape == (1432,) and np.isfinite(obs).all()
    # every history entry is the current block: built from this proprioception and the reference now
    assert len(twist2.history) == 10 and all(np.array_equal(h, current) for h in twist2.history)
    now = reference.at(sw.time_s + 0.02)
    assert np.allclose(current[6:35], now.joint_pos) and np.isclose(current[2], now.root_pos[2])
    assert np.allclose(current[35 + 5:35 + 5 + 29], proprio.q - twist2.default)
    assert not current[-29:].any()  # last action cleared
    target, _ = routed.act(sw.time_s, proprio)
    assert target.shape == (29,) and np.isfinite(target).all()


def test_an_episode_hands_over_from_holosoma_physics_to_twist2s(twist2_policy):
    from skillmotion_runner.episode_config import EpisodeConfig
    from skillmotion_runner.stepping import Episode

    asset = _wave_routed("holosoma-loco", "twist2")
    reference = Reference.of_asset(asset)
    routed = RoutedTracker.for_asset(asset, reference)
    ep = Episode(reference, routed.spec, EpisodeConfig(), scene=private_scene(routed.spec))
    routed.reset(reference, ep.proprio)
    physics = []
    while not ep.done:
        if routed.on_switch(ep.k, ep.proprio, ep.model) is not None:
            ep.spec = routed.spec
        ep.apply(*routed.act(ep.t, ep.proprio))
        physics.append((ep.model.opt.timestep, ep.spec.decimation))
        if ep.needs_physics:
            ep.physics()
        ep.after_physics()
    step = routed.schedule[0].step
    assert set(physics[:step]) == {(0.005, 4)} and set(physics[step:]) == {(0.001, 20)}
    assert ep.fall is None and ep.failure is None, (ep.fall, ep.failure)
    assert ep.k == ep.n_steps


def test_a_hand_over_keeps_the_drawn_motor_strength_and_saturation_follows_the_spec_in_control(twist2_policy):
    """Under the dynamics profile a switch gives the model the incoming spec's gains and force limits
    times the episode's drawn motor strength: what an episode of that spec alone with the same draw has;
    the saturation and safety meters read the limits in force."""
    from skillmotion_runner.episode_config import EpisodeConfig
    from skillmotion_runner.episode_metrics import EpisodeMetrics
    from skillmotion_runner.stepping import Episode

    asset = _wave_routed("holosoma-loco", "twist2")
    reference = Reference.of_asset(asset)
    routed = RoutedTracker.for_asset(asset, reference)
    config = EpisodeConfig(seed=3, perturb="dynamics")
    metrics = EpisodeMetrics(reference)
    ep = Episode(reference, routed.spec, config, observer=metrics, scene=private_scene(routed.spec))
    factor = ep.perturb.motor_factor
    assert factor is not None and not np.allclose(factor, 1.0)
    loco = build_scene(routed.spec.scene_config()).model
    assert np.allclose(ep.model.actuator_gainprm[:, 0], loco.actuator_gainprm[:, 0] * factor)
    metrics.open(ep)
    routed.reset(reference, ep.proprio)
    while not ep.done:
        if routed.on_switch(ep.k, ep.proprio, ep.model, ep.perturb.motor_factor) is not None:
            ep.spec = routed.spec
        ep.apply(*routed.act(ep.t, ep.proprio))
        if ep.needs_physics:
            ep.physics()
        ep.after_physics()
    twist2 = routed.trackers["twist2"].spec
    alone = Episode(reference, twist2, config, scene=private_scene(twist2))  # the same draw on twist2's physics
    for f in ("actuator_gainprm", "actuator_biasprm", "actuator_forcerange"):
        assert np.allclose(getattr(ep.model, f), getattr(alone.model, f), rtol=1e-12, atol=1e-12), f
    assert np.allclose(ep.model.actuator_gainprm[:, 0], np.asarray(twist2.kp) * factor)
    limit = np.asarray(twist2.effort_limit) * factor
    assert np.allclose(ep.model.actuator_forcerange[:, 1], limit)
    assert metrics.safety is not None
    assert np.allclose(metrics.force_limit, limit) and np.allclose(metrics.safety.force_limit, limit)
    assert not np.allclose(limit, np.asarray(routed.trackers["holosoma-loco"].spec.effort_limit) * factor)


def test_a_recovery_takeover_and_hand_back_keep_the_drawn_motor_strength():
    from skillmotion_runner.recovery.controllers.loco import RecoveryController
    from skillmotion_runner.stepping import initial_state

    wbt = make_tracker("holosoma-wbt-ppo").spec
    scene = private_scene(wbt)
    d = scene.new_data()
    asset = _wave_routed("holosoma-wbt-ppo", "holosoma-wbt-ppo")
    initial_state(scene, d, Reference.of_asset(asset), np.random.default_rng(0), 0.0)
    factor = np.linspace(0.9, 1.1, scene.model.nu)
    controller = RecoveryController()
    controller.takeover(scene, d, 0.0, wbt, factor)
    loco = controller.tracker.spec
    assert np.allclose(scene.model.actuator_gainprm[:, 0], np.asarray(loco.kp) * factor)
    assert np.allclose(scene.model.actuator_forcerange[:, 1], np.asarray(loco.effort_limit) * factor)
    controller.step()
    controller.hand_back()
    assert np.allclose(scene.model.actuator_gainprm[:, 0], np.asarray(wbt.kp) * factor)
    assert np.allclose(scene.model.actuator_biasprm[:, 2], -np.asarray(wbt.kd) * factor)
