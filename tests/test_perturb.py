"""Perturbation profiles and safety measures, through ``run_episode`` on the real G1 scene and trackers."""

from __future__ import annotations

import math
import re
import subprocess
import sys

import numpy as np
import pytest

from skillmotion_io.core.errors import UsageError
from skillmotion_io.ingest.convert_job import SourceFile, convert_file
from skillmotion_io.motion.standing import make_standing_asset
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.execute import run_episode
from skillmotion_runner.logs.mcap_log import McapEpisodeLogger, read_episode_mcap
from skillmotion_runner.perturb import PROFILES, Perturbation
from skillmotion_runner.records import EpisodeHeader, EpisodeRecord, Event, SegmentOutcome, StepRecord
from skillmotion_runner.reference import Reference
from skillmotion_runner.scene import build_scene
from skillmotion_runner.trackers import make_tracker

WALK = "twist2/example_motions/0807_yanjie_walk_008.pkl"


class StepLog:
    """A logger keeping what the runner hands it, to look at the executed steps."""

    def __init__(self) -> None:
        self.steps: list[StepRecord] = []
        self.events: list[Event] = []

    def open(self, header: EpisodeHeader) -> None:
        pass

    def step(self, record: StepRecord) -> None:
        self.steps.append(record)

    def event(self, event: Event) -> None:
        self.events.append(event)

    def close(self, record: EpisodeRecord) -> None:
        pass


def _trimmed(asset, seconds: float) -> Reference:
    traj = asset.trajectory
    n = int(seconds * traj.fps) + 1
    return Reference(traj.with_arrays(**{k: v[:n] for k, v in traj.arrays().items()}), asset.id)


@pytest.fixture(scope="module")
def walk3(shared_motions) -> Reference:
    path = shared_motions / WALK
    result = convert_file(SourceFile(path=path, dataset="twist2", licence=None, explicit=True))
    assert result.error is None
    return _trimmed(result.assets[0], 3.0)


@pytest.fixture(scope="module")
def stand6() -> Reference:
    asset = make_standing_asset(seconds=6.0)
    return Reference(asset.trajectory, asset.id)


def _record(ref: Reference, tracker, **config) -> dict:
    d = run_episode(ref, tracker, EpisodeConfig(**config)).to_dict()
    d.pop("wall_s")
    return d


@pytest.mark.golden
def test_nominal_leaves_the_record_as_it_was(walk3, twist2_policy):
    """Figures of this episode measured before perturbation profiles existed (same machine, MuJoCo 3; they
    hold under the lock's MuJoCo 4.2.0 and onnxruntime 1.32.0 too)."""
    tracker = make_tracker("twist2")
    rec = _record(walk3, tracker, seed=3, joint_noise_rad=0.02)
    assert rec == _record(walk3, tracker, seed=3, joint_noise_rad=0.02, perturb="nominal")
    before = {"mean_joint_error": 0.08517737044145854, "max_joint_error": 0.1560564158563836,
              "root_drift_m": 0.6935428750392574, "torque_mean_abs": 5.04868406760185,
              "torque_max_abs": 57.97518093462344, "torque_saturation": 0.0, "duration_s": 3.0}
    for key, value in before.items():
        assert rec[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    seg = rec["segments"][0]
    assert seg["dq_max"] == pytest.approx(0.18420457835846754, rel=1e-9)
    assert seg["entry_dq"] == pytest.approx(0.06997579461670442, rel=1e-9)
    assert not [e for e in rec["events"] if e["kind"] in ("perturbation", "push")]


def test_a_profile_changes_the_run_deterministically(walk3, twist2_policy):
    tracker = make_tracker("twist2")
    nominal = _record(walk3, tracker, seed=1)
    first = _record(walk3, tracker, seed=1, perturb="sim2real")
    assert _record(walk3, tracker, seed=1, perturb="sim2real") == first
    assert first["mean_joint_error"] != nominal["mean_joint_error"]
    assert _record(walk3, tracker, seed=2, perturb="sim2real")["mean_joint_error"] != first["mean_joint_error"]
    texts = [e["text"] for e in first["events"] if e["kind"] == "perturbation"]
    assert any(t.startswith("dynamics: friction") for t in texts)
    assert any(t.startswith("latency") for t in texts) and any(t.startswith("noise") for t in texts)


def test_a_push_shows_in_the_pelvis_velocity(stand6, twist2_policy):
    tracker = make_tracker("twist2")
    logs = {}
    for profile in ("nominal", "push"):
        logs[profile] = StepLog()
        rec = run_episode(stand6, tracker, EpisodeConfig(seed=5, perturb=profile), (logs[profile],))
        assert rec.success, rec.fall_cause
    pushes = [e for e in logs["push"].events if e.kind == "push"]
    assert 1 <= len(pushes) <= 3  # one every 2-4 s over 6 s
    assert 2.0 <= pushes[0].time <= 4.02
    force, angle = (float(x) for x in re.match(r"pelvis push ([\d.]+) N toward (-?\d+) deg", pushes[0].text).groups())
    assert 60 <= force <= 120
    direction = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])

    def pelvis_velocity(log: StepLog) -> np.ndarray:
        pos = np.array([s.root_pos[:2] for s in log.steps])
        return np.diff(pos, axis=0) / 0.02

    k = round(pushes[0].time / 0.02)
    window = slice(k, k + 10)  # the 0.1 s push and as long after it
    along = pelvis_velocity(logs["push"])[window] @ direction
    along_nominal = pelvis_velocity(logs["nominal"])[window] @ direction
    assert along.max() > 0.1 and along.max() > along_nominal.max() + 0.1  # impulse 6-12 N s on a 33 kg robot
    before = slice(0, k - 1)  # identical physics until the push
    np.testing.assert_array_equal(pelvis_velocity(logs["push"])[before], pelvis_velocity(logs["nominal"])[before])


def test_latency_delays_the_pd_targets_by_exactly_one_step(walk3):
    pd = make_tracker("pd")  # its targets are the reference's, whatever the state: a clean comparison
    logs = {p: StepLog() for p in ("nominal", "latency")}
    for profile, log in logs.items():
        run_episode(walk3, pd, EpisodeConfig(seed=0, perturb=profile), (log,))
    nominal = np.array([s.target for s in logs["nominal"].steps])
    late = np.array([s.target for s in logs["latency"].steps])
    n = min(len(nominal), len(late))
    assert n > 10
    np.testing.assert_array_equal(late[1:n], nominal[:n - 1])
    np.testing.assert_array_equal(late[0], nominal[0])
    assert not np.array_equal(late[1:n], nominal[1:n])


def test_dynamics_draws_friction_masses_and_motors_within_their_ranges(walk3, twist2_policy):
    tracker = make_tracker("twist2")
    scene = build_scene(tracker.spec.scene_config())
    base = scene.model
    friction, masses, gains = base.geom_friction.copy(), base.body_mass.copy(), base.actuator_gainprm.copy()
    p = Perturbation("dynamics", 7, scene, tracker.spec.control_dt)
    m = p.scene.model
    assert m is not base
    np.testing.assert_array_equal(base.geom_friction, friction)  # the cached scene is never changed
    np.testing.assert_array_equal(base.body_mass, masses)
    np.testing.assert_array_equal(base.actuator_gainprm, gains)
    mu = m.geom_friction[:, 0]
    assert np.all(mu == mu[0]) and 0.5 <= mu[0] <= 1.2
    ratio = m.body_mass[1:] / base.body_mass[1:]
    assert ratio.min() >= 0.9 and ratio.max() <= 1.1 and ratio.std() > 0.01
    motor = m.actuator_gainprm[:, 0] / base.actuator_gainprm[:, 0]
    assert motor.min() >= 0.9 and motor.max() <= 1.1 and motor.std() > 0.01
    np.testing.assert_allclose(m.actuator_forcerange[:, 1] / base.actuator_forcerange[:, 1], motor)
    np.testing.assert_allclose(m.actuator_biasprm[:, 2] / base.actuator_biasprm[:, 2], motor)  # kd with kp
    # the episode with the same seed runs on that model: its event names the friction drawn
    rec = run_episode(walk3, tracker, EpisodeConfig(seed=7, perturb="dynamics"))
    event = next(e for e in rec.events if e.kind == "perturbation")
    assert f"friction {mu[0]:.3f}" in event.text
    assert rec.mean_joint_error != run_episode(walk3, tracker, EpisodeConfig(seed=7)).mean_joint_error


def test_noise_reaches_the_tracker_not_the_measurement(walk3):
    rec = run_episode(walk3, make_tracker("kinematic"), EpisodeConfig(perturb="noise"))
    assert rec.success and rec.mean_joint_error == pytest.approx(0.0, abs=1e-12)
    pd = make_tracker("pd")
    assert run_episode(walk3, pd, EpisodeConfig(perturb="noise")).mean_joint_error \
        == run_episode(walk3, pd, EpisodeConfig()).mean_joint_error  # pd ignores what it observes


@pytest.mark.slow
def test_unknown_profile_is_a_usage_error_naming_the_profiles(walk3):
    with pytest.raises(UsageError) as err:
        run_episode(walk3, make_tracker("pd"), EpisodeConfig(perturb="storm"))
    assert all(name in err.value.message for name in PROFILES)
    res = subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", "run", "x.pkl", "--perturb", "storm"],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "unknown perturbation profile 'storm'" in res.stderr and "sim2real" in res.stderr
    assert "Traceback" not in res.stderr


def test_perturbation_events_are_logged_in_mcap_and_rerun(stand6, twist2_policy, tmp_path):
    from skillmotion_runner.logs.rerun_log import RerunEpisodeLogger
    from skillmotion_runner.logs.testing import rrd_column

    path, rrd = tmp_path / "push.mcap", tmp_path / "push.rrd"
    run_episode(stand6, make_tracker("twist2"), EpisodeConfig(seed=5, perturb="sim2real"),
                (McapEpisodeLogger(path), RerunEpisodeLogger(rrd)))
    kinds = [e["kind"] for e in read_episode_mcap(path).events]
    assert kinds.count("perturbation") == 3 and "push" in kinds
    texts = [str(v[0]) for v in rrd_column(rrd, "events", "TextLog:text", index="time")[1]]
    assert sum(t.startswith("perturbation: ") for t in texts) == 3 and any(t.startswith("push: pelvis push") for t in texts)


def test_safety_measures_are_per_segment_and_old_records_stay_readable(walk3, twist2_policy):
    rec = run_episode(walk3, make_tracker("twist2"), EpisodeConfig())
    s = rec.segments[0].safety
    assert s is not None and s.steps == 150 and rec.segments[0].entry_safety.steps == 5
    assert 0.05 < s.peak_speed_frac < 1.0  # a walk: well inside the G1's joint velocity limits
    assert s.peak_torque == pytest.approx(rec.torque_max_abs)
    assert s.foot_slip is not None and 0.0 <= s.foot_slip < 1.0
    assert (s.saturation_s > 0) == (rec.torque_saturation > 0)
    assert s.saturation_s <= 0.02 * s.steps
    again = EpisodeRecord.from_dict(rec.to_dict())
    assert again.to_dict() == rec.to_dict()
    old = rec.to_dict()
    for seg in old["segments"]:
        del seg["safety"], seg["entry_safety"]
    assert EpisodeRecord.from_dict(old).segments[0] == SegmentOutcome(**old["segments"][0])
