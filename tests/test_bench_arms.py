"""The benchmark arms' bookkeeping (skillmotion_bench.arms): what a routed episode's record keeps, and the
routing arm's summary over records."""

from __future__ import annotations

from skillmotion_bench.arms import rescore, routing_markdown, routing_summary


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
