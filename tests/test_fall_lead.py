"""The fall-lead frontier (bench/studies/fall_lead.py) judged on recorded series: the lead is counted back from the
onset of the fall condition the recording ends in, and smaller thresholds warn earlier and more often."""

from __future__ import annotations

from fall_lead import frontier, onset

CALM = {"height_drop_m": 0.0, "tilt_excess_rad": 0.0, "angmom": 0.0, "angmom_abs": 0.0, "unsupported_s": 0.0}


def series(tilts: list[float], condition_from: int | None = None) -> list[dict[str, float]]:
    return [{**CALM, "tilt_excess_rad": t, "condition": float(condition_from is not None and k >= condition_from)}
            for k, t in enumerate(tilts)]


def test_the_onset_is_the_start_of_the_last_unbroken_run_of_the_condition():
    s = series([0.0] * 10)
    for k in (3, 6, 7, 8, 9):
        s[k]["condition"] = 1.0
    assert onset(s) == 6


def test_a_fall_warned_half_a_second_before_its_condition_counts_as_early_and_a_warned_completion_as_an_alarm():
    # tilt 0.35 rad from step 0 (beyond the default 0.45 only when scaled by 0.7), 0.6 from step 20; warned
    # once a sign has held 5 steps: at step 24 (or 4, scaled), 26 steps (0.52 s) before the condition's onset
    fall = {"completed": False, "series": series([0.35] * 20 + [0.6] * 40, condition_from=50)}
    done = {"completed": True, "series": series([0.35] * 10 + [0.0] * 40)}
    strict, loose = frontier([fall, done], [1.0, 0.7], lead_s=0.5)
    assert (strict["warned"], strict["warned_early"], strict["false_alarms"]) == (1, 1, 0)
    assert strict["leads_s"] == [0.52]
    assert (loose["warned_early"], loose["false_alarms"]) == (1, 1) and loose["leads_s"] == [0.92]
    assert frontier([fall], [1.0], lead_s=0.6)[0]["warned_early"] == 0
