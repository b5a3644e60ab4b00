"""Supervised execution (skillmotion_runner.recovery.supervise) on real clips, real trackers and MuJoCo: a routed composition
handing over between TWIST2 and holosoma WBT, and a pushed walk caught by LOCO and resumed by replanning."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from skillmotion.library_replanner import LibraryReplanner
from skillmotion_composer.api import compose_labels
from skillmotion_composer.library_source import SkillSource
from skillmotion_io.cli.main import main
from skillmotion_io.codecs import write_asset
from skillmotion_io.ingest.admission import admit
from skillmotion_io.ingest.convert_job import SourceFile, convert_file
from skillmotion_io.library.store import Library
from skillmotion_io.model.composition import Composition
from skillmotion_io.motion.standing import make_standing_asset
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.execute import run_episode
from skillmotion_runner.jobs import RunJob, run_jobs, tracker_for
from skillmotion_runner.logs.mcap_log import read_episode_mcap
from skillmotion_runner.recovery import recover_jobs
from skillmotion_runner.recovery.config import RecoveryConfig, RecoveryPolicy
from skillmotion_runner.recovery.supervise import Supervisor
from skillmotion_runner.reference import Reference

CLIPS = {"walk": "gmt/motions/walk_stand.pkl", "squat": "gmt/motions/squat.pkl"}
WALK = "gmt/walk_stand.pkl"
LOCO = RecoveryConfig(controller="loco")


@pytest.fixture(scope="module")
def library(shared_motions, twist2_policy, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("supervise") / "lib.skm-lib"
    with Library(path, mode="a") as lib:
        for label, rel in CLIPS.items():
            res = convert_file(SourceFile(path=shared_motions / rel, dataset="gmt", licence=None, explicit=True))
            assert res.error is None, res.error
            lib.add_many([a.replace(semantic=replace(a.semantic, label=label)) for a in res.assets])
        lib.add(admit(make_standing_asset(), motion=True))
    return path


def _routed(library: Path, walk: str, squat: str):
    """walk then squat, the walk's segment naming ``walk``, the transition and the squat ``squat``."""
    with Library(library) as lib:
        asset = compose_labels(["walk", "squat"], SkillSource.from_library(lib, {"walk", "squat"})).asset
    comp = asset.semantic.provenance.composition
    doc = comp.to_dict()
    for s in doc["segments"]:
        s["tracker"] = walk if s["kind"] == "skill" and s["asset_id"] == WALK else squat
    return asset.replace(semantic=replace(asset.semantic, provenance=replace(
        asset.semantic.provenance, composition=Composition.from_dict(doc))))


@pytest.mark.slow
def test_a_routed_sequence_hands_over_inside_the_transition_and_logs_the_switch(library, tmp_path, capsys):
    path = tmp_path / "routed.skm.zip"
    write_asset(_routed(library, "twist2", "holosoma-wbt-ppo"), path)
    mcap = tmp_path / "routed.mcap"
    capsys.readouterr()
    assert main(["run", str(path), "--mcap", str(mcap), "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)[0]
    routing = rec["routing"]
    assert routing["segment_trackers"] == ["twist2", "holosoma-wbt-ppo", "holosoma-wbt-ppo"]
    assert [sw["from_tracker"] + ">" + sw["to_tracker"] for sw in routing["switches"]] == ["twist2>holosoma-wbt-ppo"]
    assert routing["ran"][0] == ["twist2"] and routing["ran"][2] == ["holosoma-wbt-ppo"]
    assert set(routing["ran"][1]) <= {"twist2", "holosoma-wbt-ppo"}  # the hand-over is inside the transition
    switch = routing["switches"][0]
    seam = rec["segments"][1]
    assert seam["kind"] != "skill" and seam["start_s"] <= switch["time_s"] <= seam["end_s"] + 0.02
    logged = [e for e in read_episode_mcap(mcap).events if e["kind"] == "tracker_switch"]
    assert len(logged) == 1 and logged[0]["time"] == pytest.approx(switch["time_s"])
    assert "twist2 -> holosoma-wbt-ppo" in logged[0]["text"]
    assert rec["duration_s"] > switch["time_s"]  # the episode ran past the hand-over under WBT


@pytest.mark.slow
def test_a_routed_job_runs_without_the_recovery_package(library, tmp_path):
    """A routed composition run as a job, in a fresh interpreter: it hands over, and nothing of
    skillmotion_runner.recovery is ever imported (the import graph says so statically: test_import_graph)."""
    import subprocess
    import sys

    path = tmp_path / "routed.skm.zip"
    write_asset(_routed(library, "twist2", "holosoma-wbt-ppo"), path)
    script = ("import json, sys\n"
              "from skillmotion_runner.jobs import RunJob, run_jobs\n"
              f"rec = run_jobs([RunJob(asset={str(path)!r}, log='none')])[0]\n"
              "loaded = sorted(m for m in sys.modules if m.startswith('skillmotion_runner.recovery'))\n"
              "print(json.dumps({'switches': len(rec['routing']['switches']), 'loaded': loaded}))\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.splitlines()[-1]) == {"switches": 1, "loaded": []}


def test_a_segment_naming_an_unavailable_tracker_is_skm803_and_exit_2(library, tmp_path, capsys):
    path = tmp_path / "bad.skm.zip"
    write_asset(_routed(library, "twist2", "no-such-tracker"), path)
    capsys.readouterr()
    assert main(["run", str(path), "--mcap", str(tmp_path / "bad.mcap")]) == 2
    err = capsys.readouterr().err
    assert "SKM803" in err and "no-such-tracker" in err and "segment 1" in err and "Traceback" not in err
    assert not (tmp_path / "bad.mcap").exists()


@pytest.mark.slow
def test_without_recover_and_without_routing_the_record_is_the_plain_episodes(library):
    with Library(library) as lib:
        asset = lib.get(WALK)
    plain = run_episode(Reference.of_asset(asset), tracker_for("twist2"), EpisodeConfig(seed=3)).to_dict()
    via_jobs = run_jobs([RunJob(asset=WALK, library=str(library), seed=3, log="none")])[0]
    assert "recovery" not in via_jobs and "routing" not in via_jobs
    assert via_jobs.pop("source")["id"] == WALK and via_jobs.pop("environment")["packages"]["mujoco"]
    for rec in (plain, via_jobs):
        rec.pop("wall_s"), rec.pop("logs", None)
    assert via_jobs == plain
    # a recovering run that predicts nothing is the same episode, plus its (zero) counts; the runner's own
    # run_jobs hands recovering jobs to the recovery package's
    recovering = [RunJob(asset=WALK, library=str(library), seed=3, log="none", recover=True)]
    with pytest.raises(ValueError, match="recover_jobs"):
        run_jobs(recovering)
    watched = recover_jobs.run_jobs(recovering)[0]
    counts = watched.pop("recovery")
    watched.pop("wall_s"), watched.pop("logs"), watched.pop("source"), watched.pop("environment")
    assert (counts["predictions"], counts["takeovers"], counts["replans"]) == (0, 0, 0)
    assert watched == plain


@pytest.mark.slow
def test_a_prediction_confirmed_by_the_fall_condition_takes_over_too_late(library):
    """The GMT walk, 250 N backwards for 0.2 s at 1 s (the 'shove' profile): TWIST2 alone falls. Under the
    confirmation rule that waits for the fall condition (skillmotion_runner.recovery.config.ConfirmRule()) the predictions
    of 1.5, 2.48 and 2.72 s take nothing over; LOCO takes over at 3.1 s, where the condition begins, and is
    too late: the reason the supervisor's default takes over at the first prediction."""
    from skillmotion_runner.recovery.config import ConfirmRule

    with Library(library) as lib:
        asset = lib.get(WALK)
    alone = run_episode(Reference.of_asset(asset), tracker_for("twist2"), EpisodeConfig(perturb="shove"))
    assert not alone.success and alone.fall_time is not None
    policy = RecoveryPolicy(confirm=ConfirmRule(), recovery=RecoveryConfig(controller="loco"))
    out = Supervisor(Reference.of_asset(asset), tracker_for("twist2"), EpisodeConfig(perturb="shove"),
                     policy=policy, replanner=LibraryReplanner.from_library(library), plan=["walk"],
                     recovery_tracker=tracker_for("holosoma-loco").fork()).run()
    rec, c = out.to_dict(), out.recovery
    assert c is not None
    assert c["takeovers"] == 1 and c["predictions"] == c["unconfirmed"] + 1 >= 2 and not rec["success"]
    assert c["recoveries"][0]["confirmed"].startswith("with the fall condition: ")
    ev = [(e["kind"], e["time"]) for e in rec["events"] if e["kind"] not in ("seam", "segment_start")]
    assert ev[0][0] == "push" and ev[1][0] == "fall_predicted" and ev[-2][0] == "recovery_takeover"
    assert ev[1][1] < ev[-2][1] <= alone.fall_time + 1e-6  # no earlier than the condition the plain run fell by


@pytest.mark.slow
def test_run_recover_auto_steps_out_of_a_shove_with_loco_and_completes_the_walk(library, capsys):
    """``run --recover --recovery-controller auto``: at the first prediction the centre of mass drifts about 2 m/s beyond the
    walk, above ``step_above_m_s``, so LOCO steps (the tracker settling in place falls: ``--recover``)."""
    capsys.readouterr()
    base = ["run", WALK, "--library", str(library), "--perturb", "shove", "--json", "--log", "none"]
    assert main([*base, "--recover", "--recovery-controller", "auto"]) == 0
    rec = json.loads(capsys.readouterr().out)[0]
    c = rec["recovery"]
    assert rec["success"] and (c["takeovers"], c["caught"], c["replans"]) == (1, 1, 1)
    r = c["recoveries"][0]
    assert r["controller"] == "loco" and r["drift_m_s"] > RecoveryConfig().step_above_m_s
    assert r["confirmed"].startswith("predicted for ")
    assert main([*base, "--recover"]) == 0
    settled = json.loads(capsys.readouterr().out)[0]
    assert settled["recovery"]["recoveries"][0]["controller"] == "tracker"
    assert not settled["success"] and settled["fall_cause"].startswith("recovery failed: fell")


@pytest.mark.slow
def test_a_pushed_walk_is_caught_replanned_and_completed_in_one_record(library, tmp_path):
    """The shove of the walk with every prediction taking over (the default) and LOCO recovering: LOCO
    catches it 0.5 s after the push, the robot stands 0.12 rad (mean joint error) from the walk, too far to
    hand back, so the walk is replanned from the measured state and completed; one MCAP on one clock."""
    from skillmotion_runner.logs.mcap_log import McapEpisodeLogger

    with Library(library) as lib:
        asset = lib.get(WALK)
    mcap = tmp_path / "caught.mcap"
    out = Supervisor(Reference.of_asset(asset), tracker_for("twist2"), EpisodeConfig(perturb="shove"),
                     (McapEpisodeLogger(mcap),), policy=RecoveryPolicy(recovery=LOCO),
                     replanner=LibraryReplanner.from_library(library), plan=["walk"],
                     recovery_tracker=tracker_for("holosoma-loco").fork()).run()
    rec, c = out.to_dict(), out.recovery
    assert c is not None
    assert (c["predictions"], c["takeovers"], c["caught"], c["failed"], c["handbacks"], c["replans"]) == \
        (1, 1, 1, 0, 0, 1)
    assert c["recoveries"][0]["pose_error_rad"] > RecoveryPolicy().handback_max_error_rad
    assert rec["success"] and c["plan"] == ["walk"] and c["plan_completed"] == [True]
    kinds = [e["kind"] for e in rec["events"] if e["kind"] not in ("seam", "segment_start")]
    assert kinds == ["push", "fall_predicted", "recovery_takeover", "recovery_stable", "replan"]
    ev = {e["kind"]: e["time"] for e in rec["events"]}
    assert 1.0 <= ev["fall_predicted"] == ev["recovery_takeover"] < ev["recovery_stable"] == ev["replan"]
    # one record on one clock: the interrupted walk, the recovery, then the replanned walk after it
    segs = rec["segments"]
    assert [s["kind"] for s in segs][:2] == ["skill", "recovery"] and not segs[0]["completed"]
    assert segs[1]["start_s"] == pytest.approx(ev["recovery_takeover"]) and segs[1]["completed"]
    assert segs[-1]["kind"] == "skill" and segs[-1]["completed"] and segs[-1]["start_s"] > ev["replan"]
    assert rec["duration_s"] == pytest.approx(segs[-1]["end_s"], abs=0.03)
    logged = read_episode_mcap(mcap)
    assert [e["kind"] for e in logged.events if e["kind"] not in ("seam", "segment_start")] == kinds
    times = np.array([s["time"] for s in logged.steps])
    assert np.all(np.diff(times) > 0) and times[-1] == pytest.approx(rec["duration_s"])
    assert np.allclose(np.diff(times), 0.02)  # every control step logged, the recovery's too


def test_a_stable_robot_near_the_reference_is_handed_back_without_a_replan(library):
    """The same catch with a hand-back bound above its 0.12 rad: TWIST2 resumes the walk where it was
    interrupted, after the recovery's pause, and completes it; no replan, no replanner needed."""

    with Library(library) as lib:
        asset = lib.get(WALK)
    ref = Reference.of_asset(asset)
    out = Supervisor(ref, tracker_for("twist2"), EpisodeConfig(perturb="shove"),
                     policy=RecoveryPolicy(recovery=LOCO, handback_max_error_rad=0.3), replanner=None,
                     plan=["walk"], recovery_tracker=tracker_for("holosoma-loco").fork()).run()
    rec, c = out.record, out.recovery
    assert c is not None and (c["takeovers"], c["caught"], c["handbacks"], c["replans"]) == (1, 1, 1, 0)
    kinds = [e.kind for e in rec.events if e.kind not in ("seam", "segment_start")]
    assert kinds == ["push", "fall_predicted", "recovery_takeover", "recovery_stable", "recovery_handback"]
    ev = {e.kind: e.time for e in rec.events}
    pause = ev["recovery_handback"] - ev["recovery_takeover"]
    assert pause > 0.5 and rec.duration_s == pytest.approx(ref.duration_s + pause, abs=0.05)
    segs = [s for s in rec.segments]
    assert [s.kind for s in segs] == ["skill", "recovery", "skill"] and not segs[0].completed
    assert segs[2].completed and segs[2].start_s == pytest.approx(pause, abs=0.03)
    assert rec.success == c["plan_completed"][0]


def test_a_recovery_that_does_not_become_stable_is_a_failure_with_its_reason(library):
    with Library(library) as lib:
        asset = lib.get(WALK)
    policy = RecoveryPolicy(recovery=replace(LOCO, timeout_s=0.4))  # too short to settle after the shove
    out = Supervisor(Reference.of_asset(asset), tracker_for("twist2"), EpisodeConfig(perturb="shove"),
                     policy=policy, replanner=LibraryReplanner.from_library(library), plan=["walk"],
                     recovery_tracker=tracker_for("holosoma-loco").fork()).run()
    rec, c = out.record, out.recovery
    assert c is not None and (c["takeovers"], c["caught"], c["failed"], c["replans"]) == (1, 0, 1, 0)
    assert not rec.success and rec.fall_cause == "recovery failed: not stable within 0.4 s"
    assert rec.fall_time == pytest.approx(rec.duration_s)
    assert [e.kind for e in rec.events][-1] == "recovery_failed"
    assert c["plan_completed"] == [False]


@pytest.mark.slow
def test_the_bench_arms_on_a_shoved_two_skill_plan(library):
    """The recovery arm scores the task's plan (not the replanned segments) and counts its takeovers; on a
    library gated with TWIST2 alone the routing arm gives every skill to TWIST2: CHOREO's composition."""
    from skillmotion_bench import long_horizon as lh
    from skillmotion_bench.arms import recovery_rates

    job = lambda v, p: lh.EpisodeJob(task_id="t", plan=("walk", "squat"), method=v if v not in ("routing", "recovery")  # noqa: E731
                                     else "choreo", variant=v, library=str(library), perturb=p)
    plain, recovering, routed = lh.run_jobs([job("choreo", "shove"), job("recovery", "shove"), job("routing", "nominal")])
    assert not plain["success"] and plain["fell"]
    c = recovering["recovery"]
    assert c["takeovers"] >= 1 and c["caught"] + (0 if recovering["success"] else 1) >= 1
    assert recovering["progress"] >= plain["progress"]
    assert recovering["success"] == (recovering["progress"] == 1.0)
    assert len(recovering["boundaries"]) == 1
    choreo = lh.run_jobs([job("choreo", "nominal")])[0]
    assert routed["composed_sha256"] == choreo["composed_sha256"] and routed["success"] == choreo["success"]
    rates = recovery_rates([plain, recovering])
    assert rates["episodes"] == 1 and rates["takeovers"] == c["takeovers"]
    from skillmotion_bench.arms import routing_summary

    assert routing_summary([routed]) == {"episodes": 1, "with_switches": 0, "switches": 0, "episodes_naming": {},
                                         "unrouted": 1}
    assert rates["false_alarm_rate"]["n"] == 0  # plain CHOREO did not complete this (task, seed)


@pytest.mark.slow
def test_a_segment_table_naming_one_tracker_wins_over_tracker_with_a_note(library, tmp_path, capsys):
    """Every segment names holosoma-wbt-ppo: the asset runs with it whatever --tracker says (SPEC.md
    section 5), an explicit conflicting --tracker gets one note line; a table naming the tracker that
    runs anyway, or none, leaves the record as it was."""
    named = tmp_path / "wbt.skm.zip"
    write_asset(_routed(library, "holosoma-wbt-ppo", "holosoma-wbt-ppo"), named)
    capsys.readouterr()
    assert main(["run", str(named), "--tracker", "twist2", "--json", "--log", "none"]) == 0
    out = capsys.readouterr()
    rec = json.loads(out.out)[0]
    assert rec["tracker"] == "holosoma-wbt-ppo" and "routing" not in rec
    notes = [line for line in out.err.splitlines() if line.startswith("note: ")]
    assert len(notes) == 1 and "holosoma-wbt-ppo" in notes[0] and "twist2" in notes[0]
    assert main(["run", str(named), "--json", "--log", "none"]) == 0  # the default tracker: no note
    out = capsys.readouterr()
    assert json.loads(out.out)[0]["tracker"] == "holosoma-wbt-ppo" and "note: " not in out.err
    wbt = run_episode(Reference.of_asset(_routed(library, "holosoma-wbt-ppo", "holosoma-wbt-ppo")),
                      tracker_for("holosoma-wbt-ppo"), EpisodeConfig()).to_dict()
    assert (rec["success"], rec["mean_joint_error"], rec["duration_s"]) == \
        (wbt["success"], wbt["mean_joint_error"], wbt["duration_s"])
    # the same tracker named, or none: the record is the plain one's, without a note
    with Library(library) as lib:
        plain_asset = compose_labels(["walk", "squat"], SkillSource.from_library(lib, {"walk", "squat"})).asset
    assert all(s.tracker is None for s in plain_asset.semantic.provenance.composition.segments)  # CHOREO, no routing
    write_asset(_routed(library, "twist2", "twist2"), tmp_path / "same.skm.zip")
    write_asset(plain_asset, tmp_path / "plain.skm.zip")
    same = run_jobs([RunJob(asset=str(tmp_path / "same.skm.zip"), log="none")])
    plain = run_jobs([RunJob(asset=str(tmp_path / "plain.skm.zip"), log="none")])
    drop = lambda r: {k: v for k, v in r.items() if k not in ("wall_s", "asset", "source")}  # noqa: E731
    assert "tracker_note" not in same[0] and "tracker_note" not in plain[0]
    assert drop(same[0]) == drop(plain[0]) and same[0]["tracker"] == "twist2"


def test_after_a_replan_each_remaining_skill_keeps_its_tracker_by_plan_index(library, twist2_policy):
    """walk (TWIST2) then squat (holosoma WBT): a remainder replanned from a standing state routes by plan
    index: from the walk, the walk to TWIST2 and its transition and the squat to WBT, with one hand-over;
    from the squat, every segment to WBT and no hand-over; the original table's tracker instances."""
    from skillmotion_runner.recovery.state import measured_state
    from skillmotion_runner.routing import RoutedTracker, private_scene
    from skillmotion_runner.stepping import initial_state

    asset = _routed(library, "twist2", "holosoma-wbt-ppo")
    table = RoutedTracker.for_asset(asset, Reference.of_asset(asset), make=lambda n: tracker_for(n).fork())
    standing = Reference.of_asset(make_standing_asset())
    scene = private_scene(table.spec)
    d = scene.new_data()
    initial_state(scene, d, standing, np.random.default_rng(0), 0.0)
    replanner = LibraryReplanner.from_library(library)
    both = replanner.replan(["walk", "squat"], measured_state(scene, d))
    kinds = [s.kind for s in both.segments]
    routed = table.for_remainder(both, 0)
    first_squat = kinds.index("skill", kinds.index("skill") + 1)
    assert list(routed.per_segment) == ["twist2" if i < kinds.index("skill") + 1 else "holosoma-wbt-ppo"
                                        for i in range(len(kinds))]
    assert routed.per_segment[first_squat] == "holosoma-wbt-ppo"
    assert [(sw.from_tracker, sw.to_tracker) for sw in routed.schedule] == [("twist2", "holosoma-wbt-ppo")]
    assert routed.trackers["twist2"] is table.trackers["twist2"]
    squat = table.for_remainder(replanner.replan(["squat"], measured_state(scene, d)), 1)
    assert set(squat.per_segment) == {"holosoma-wbt-ppo"} and squat.schedule == ()


@pytest.mark.slow
def test_a_scheduled_takeover_on_a_calm_walk_settles_replans_and_completes(library):
    """The benchmark's scheduled predictor (``bench/studies/recovery_trial.py --lead``) through ``make_predictor``: on
    the nominal walk, where nothing predicts a fall, the takeover comes at the scheduled 1.0 s; TWIST2
    settles to a stand, the walk is replanned from the measured state and completed, and no later sign
    takes over again."""
    from functools import partial

    from recovery_trial import ScheduledPredictor

    with Library(library) as lib:
        asset = lib.get(WALK)
    out = Supervisor(Reference.of_asset(asset), tracker_for("twist2").fork(), EpisodeConfig(),
                     policy=RecoveryPolicy(), replanner=LibraryReplanner.from_library(library), plan=["walk"],
                     make_predictor=partial(ScheduledPredictor, at=1.0)).run()
    rec, c = out.record, out.recovery
    assert c is not None and (c["predictions"], c["takeovers"], c["caught"], c["replans"]) == (1, 1, 1, 1)
    assert c["recoveries"][0]["takeover_s"] == pytest.approx(1.0, abs=0.021)
    assert c["recoveries"][0]["predicted"]["cause"] == "scheduled takeover at 1.00 s"
    assert rec.success and c["plan_completed"] == [True]
    plain = Supervisor(Reference.of_asset(asset), tracker_for("twist2").fork(), EpisodeConfig(),
                       policy=RecoveryPolicy(), replanner=LibraryReplanner.from_library(library), plan=["walk"]).run()
    assert plain.recovery is not None and plain.recovery["takeovers"] == 0  # the default predictor: no alarm


@pytest.mark.slow
def test_a_composed_run_names_each_segment_once_in_its_events(library):
    """Entering a seam is a ``seam`` event whose text is the seam's name ('seam into squat'), not the kind
    twice ('seam seam into squat'); entering a skill is a ``segment_start`` event 'skill squat'."""
    with Library(library) as lib:
        asset = compose_labels(["walk", "squat"], SkillSource.from_library(lib, {"walk", "squat"})).asset
    rec = run_episode(Reference.of_asset(asset), tracker_for("twist2"), EpisodeConfig())
    texts = {(e.kind, e.text) for e in rec.events if e.kind in ("seam", "segment_start")}
    names = {(s.kind, s.name) for s in Reference.of_asset(asset).segments}
    assert ("segment_start", "skill squat") in texts and ("skill", "squat") in names
    seams = [t for k, t in texts if k == "seam"]
    assert seams and all(t.split()[0] != t.split()[1] for t in seams)
    assert set(seams) <= {n for k, n in names if k != "skill"}
