"""The look-ahead (skillmotion_runner.recovery.predict.look_ahead): a clone of TWIST2 rolled forward on the nominal model reproduces the
episode it was cloned from, leaves that episode untouched, foresees the fall of a shoved walk, and, in a
supervised episode, confirms the takeover it precedes."""

from __future__ import annotations

import numpy as np
import pytest

import skillmotion_runner.recovery.predict as lookahead_module
from skillmotion_io.ingest.convert_job import SourceFile, convert_file
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.execute import advance, run_episode
from skillmotion_runner.jobs import tracker_for
from skillmotion_runner.recovery.config import LookaheadConfig, RecoveryPolicy
from skillmotion_runner.recovery.predict import look_ahead
from skillmotion_runner.recovery.supervise import Supervisor
from skillmotion_runner.reference import Reference
from skillmotion_runner.stepping import Episode

WALK = "gmt/motions/walk_stand.pkl"


@pytest.fixture(scope="module")
def walk(shared_motions, twist2_policy) -> Reference:
    res = convert_file(SourceFile(path=shared_motions / WALK, dataset="gmt", licence=None, explicit=True))
    assert res.error is None, res.error
    return Reference.of_asset(res.assets[0])


def _episode_at(reference: Reference, t: float, perturb: str = "nominal"):
    tracker = tracker_for("twist2").fork()
    ep = Episode(reference, tracker.spec, EpisodeConfig(perturb=perturb))
    tracker.reset(reference, ep.observation)
    while ep.t < t - 1e-9:
        advance(ep, tracker)
    return ep, tracker


def test_a_rollout_reproduces_the_nominal_episode_and_leaves_it_untouched(walk, monkeypatch):
    ep, tracker = _episode_at(walk, 1.5)
    qpos, history, last = ep.data.qpos.copy(), [h.copy() for h in tracker.history], tracker.last_action.copy()
    ends: list[np.ndarray] = []
    step = lookahead_module.advance
    monkeypatch.setattr(lookahead_module, "advance", lambda e, d: (step(e, d), ends.append(e.data.qpos.copy())))
    out = look_ahead(ep.spec, ep.data, tracker, ep.reference, ep.t, 0.5)
    assert not out.falls and out.time is None and len(ends) == 25
    assert np.array_equal(ep.data.qpos, qpos) and np.array_equal(tracker.last_action, last)
    assert all(np.array_equal(a, b) for a, b in zip(tracker.history, history, strict=True))
    while ep.t < 2.0 - 1e-9:  # the episode itself, 0.5 s on: where the rollout ended, to the bit
        advance(ep, tracker)
    assert np.array_equal(ends[-1], ep.data.qpos)


def test_a_rollout_foresees_the_fall_of_a_shoved_walk(walk):
    """The 'shove' profile pushes the walk 250 N backwards for 0.2 s at 1 s; TWIST2 alone falls, its fall
    condition beginning about 3.1 s. Just after the push (nothing else perturbs this profile) the rollout
    shows the condition beginning at the same step, and a shorter one, ending before it, does not."""
    alone = run_episode(walk, tracker_for("twist2").fork(), EpisodeConfig(perturb="shove"))
    assert not alone.success and alone.fall_time is not None
    ep, tracker = _episode_at(walk, 1.3, perturb="shove")
    out = look_ahead(ep.spec, ep.data, tracker, ep.reference, ep.t, 2.5)
    assert out.falls and out.cause and out.time == pytest.approx(alone.fall_time, abs=1e-6)
    assert not look_ahead(ep.spec, ep.data, tracker, ep.reference, ep.t, alone.fall_time - ep.t - 0.1).falls


def test_a_supervised_shove_is_taken_over_once_a_look_ahead_confirms_it(walk):
    policy = RecoveryPolicy(lookahead=LookaheadConfig(horizon_s=1.0))
    assert RecoveryPolicy.from_dict(policy.to_dict()) == policy
    out = Supervisor(walk, tracker_for("twist2").fork(), EpisodeConfig(perturb="shove"), policy=policy).run()
    c = out.recovery
    assert c is not None and c["lookaheads"] >= 1 and c["takeovers"] == 1
    assert "look-ahead:" in c["recoveries"][0]["predicted"]["cause"]
    # the prediction at 1.5 s is dismissed (the rollout stays up within its second); the next is confirmed
    assert (c["predictions"], c["lookaheads"], c["dismissed"], c["takeovers"]) == (2, 2, 1, 1)
    kinds = [e["kind"] for e in out.to_dict()["events"]]
    assert kinds.index("fall_dismissed") < kinds.index("recovery_takeover")


def test_the_config_refuses_a_negative_horizon_and_unknown_fields():
    assert not LookaheadConfig().enabled and LookaheadConfig(horizon_s=0.5).enabled
    with pytest.raises(ValueError, match="horizon_s"):
        LookaheadConfig(horizon_s=-1.0)
    with pytest.raises(ValueError, match="unknown field 'depth'"):
        LookaheadConfig.from_dict({"depth": 3})

