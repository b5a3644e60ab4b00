"""The benchmark arms' bookkeeping (skillmotion_bench.arms): what a routed episode's record keeps, and the
routing arm's summary over records, and the recovery arm's rates with the episodes it saved and lost."""

from __future__ import annotations

from skillmotion_bench.arms import (
    recovery_markdown,
    recovery_rates,
    rescore,
    routing_markdown,
    routing_summary,
)


def test_a_routed_episode_keeps_the_trackers_its_segments_name_and_its_hand_overs():
    record = {"variant": "routing", "progress": 1.0}
    episode = {"routing": {"segment_trackers": ["twist2", "twist2", "holosoma-wbt-ppo", None],
                           "switches": [{"step": 120, "from_tracker": "twist2", "to_tracker": "holosoma-wbt-ppo"}]}}
    rescore(record, episode)
    assert record["routing"] == {"trackers": ["holosoma-wbt-ppo", "twist2"], "switches": 1}
    assert record["progress"] == 1.0  # no recovery part: progress untouched


def test_the_routing_summary_counts_hand_overs_and_the_trackers_named():
    records = [{"variant": "routing", "routing": {"trackers": ["holosoma-wbt-ppo", "twist2"], "switches": 2}},
               {"variant": "routing", "routing": {"trackers": ["twist2"], "switches": 0}},
               {"variant": "routing"},
               {"variant": "choreo"}]
    s = routing_summary(records)
    assert s == {"episodes": 3, "with_switches": 1, "switches": 2,
                 "episodes_naming": {"holosoma-wbt-ppo": 1, "twist2": 2}, "unrouted": 1}
    text = routing_markdown(s)
    assert "3 episodes, 1 with a tracker hand-over (2 hand-overs)" in text and "twist2 2" in text


def test_the_recovery_rates_name_the_episodes_recovery_saved_and_lost():
    def ep(variant, task, seed, success, takeovers=0, caught=0):
        r = {"variant": variant, "task_id": task, "tracker": "twist2", "seed": seed, "success": success}
        if variant == "recovery":
            r["recovery"] = {"takeovers": takeovers, "caught": caught, "replans": caught}
        return r

    records = [ep("choreo", "a", 0, False), ep("recovery", "a", 0, True, 1, 1),  # saved
               ep("choreo", "b", 1, True), ep("recovery", "b", 1, False, 1, 0),  # lost to a false alarm
               ep("choreo", "c", 0, True), ep("recovery", "c", 0, True, 1, 1),  # a false alarm, caught
               ep("choreo", "d", 2, False), ep("recovery", "d", 2, False, 1, 0),  # a fall not caught
               ep("recovery", "e", 0, True)]  # no plain run to compare with: neither saved nor lost
    rates = recovery_rates(records)
    assert (rates["episodes"], rates["takeovers"], rates["caught"]) == (5, 4, 2)
    assert rates["saved_episodes"] == ["a seed 0"] and rates["lost_episodes"] == ["b seed 1"]
    assert (rates["false_alarm_rate"]["k"], rates["false_alarm_rate"]["n"]) == (2, 2)
    text = recovery_markdown(rates)
    assert "completed only with recovery: 1 (a seed 0); completed only without it: 1 (b seed 1)." in text
