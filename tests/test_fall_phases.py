"""``bench/studies/fall_phases.py``: the phase each fall is counted in, and first skills by survival share."""

from __future__ import annotations

from fall_phases import by_survival, phases


def _record(variant: str, fell_at: float | None, starts: list[float], assets: list[str]) -> dict:
    return {"variant": variant, "method": variant.split("-")[0], "tracker": "holosoma-wbt-ppo",
            "success": fell_at is None, "fell": fell_at is not None, "fall_time": fell_at,
            "boundaries": [{"start_s": s} for s in starts], "assets": {a: "sha" for a in assets}}


def test_each_fall_is_counted_in_one_phase_by_the_transitions_start():
    starts = [3.0, 7.0]
    records = [_record("choreo", None, starts, ["a", "b"]), _record("choreo", 2.9, starts, ["a", "b"]),
               _record("choreo", 3.0, starts, ["a", "b"]), _record("choreo", 5.5, starts, ["a", "b"]),
               _record("choreo", 5.6, starts, ["a", "b"]), _record("direct", 9.0, starts, ["a", "b"]),
               _record("direct", 1.0, [], ["a"])]
    got = phases(records, 2.5)
    c = got[("choreo", "holosoma-wbt-ppo")]
    assert (c["episodes"], c["successes"]) == (5, 1)
    assert c["fell in the first skill"] == 1  # 2.9 s, before the first transition
    assert c["fell within 2.5 s of a transition's start"] == 2  # 3.0 and 5.5 s: the window is closed
    assert c["fell later"] == 1  # 5.6 s
    d = got[("direct", "holosoma-wbt-ppo")]
    assert d["fell within 2.5 s of a transition's start"] == 1 and d["fell in the first skill"] == 1


def test_first_skills_are_grouped_by_their_assets_survival_and_the_standing_asset_is_not_a_skill():
    survival = {"robust": 1.0, "fragile": 0.0}
    records = [_record("choreo", 1.0, [3.0], ["fragile", "robust"]),
               _record("choreo", 4.0, [3.0], ["robust", "fragile"]),
               _record("direct", None, [3.0], ["skillmotion/stand", "robust", "unknown"])]
    used, first = by_survival(records, survival, "holosoma-wbt-ppo")
    assert first == {0.0: [1, 1], 1.0: [2, 0]}  # the fall at 4.0 s is in the second skill
    assert used["choreo"] == {0.0: 2, 1.0: 2} and used["direct"] == {1.0: 1, None: 1}
    assert by_survival(records, survival, "twist2") == ({}, {})
