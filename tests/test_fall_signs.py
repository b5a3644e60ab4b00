"""The sign sweep (bench/studies/fall_signs.py) on recorded series: a value that rises well before the falls'
fall condition and never in completed runs is found as an early sign; one that rises only just before
counts as late; a value that warns completed runs too is held to the false-alarm budget."""

from __future__ import annotations

import numpy as np
import pytest
from fall_signs import first_held, low_pass, sweep

N, ONSET = 200, 150  # steps of 0.02 s; the falls' condition begins at step 150 (3 s)


def run(completed: bool, early: float, late: float, noisy: float) -> dict:
    """One recorded run: ``early`` from step 50 (2 s before the onset), ``late`` from step 140 (0.2 s before),
    ``noisy`` throughout."""
    series = []
    for k in range(N):
        series.append({"early": early if k >= 50 else 0.0, "late": late if k >= 140 else 0.0,
                       "noisy": noisy, "unsupported_s": 0.0,
                       "condition": float(not completed and k >= ONSET)})
    return {"completed": completed, "series": series}


def test_first_held_and_low_pass():
    m = np.array([0, 1, 1, 0, 1, 1, 1, 0], dtype=bool)
    assert (first_held(m, 2), first_held(m, 3), first_held(m, 4), first_held(m[:1], 2)) == (1, 4, None, None)
    x = np.array([0.0] + [1.0] * 99)
    y = low_pass(x, 0.2, 0.02)
    assert y[0] == 0.0 and 0.6 < y[10] < 0.7 and y[-1] == pytest.approx(1.0, abs=1e-3)  # 1 - e^-1 after tau
    assert low_pass(x, 0.0, 0.02) is x


def test_an_early_sign_is_found_a_late_one_is_not_and_false_alarms_are_budgeted():
    falls = [run(False, early=1.0, late=1.0, noisy=1.0) for _ in range(4)]
    done = [run(True, early=0.0, late=0.0, noisy=1.0 if i < 3 else 0.0) for i in range(6)]
    rows = {r.values: r for r in sweep(falls + done, lead_s=1.5, window_s=2.5, quantiles=[0.5, 0.99],
                                       taus=[0.0], holds=[5], max_false_alarms=0)}
    assert rows[("early",)].warned_early == 4 and rows[("early",)].false_alarms == 0
    assert rows[("late",)].warned_early == 0  # warned 0.2 s before the onset: too late
    # 'noisy' is at 1 in 3 completed runs: above their median it warns those 3 (over the budget of 0), and
    # above their 99th percentile (1) it warns nothing, falls included; with 'early' it warns the falls only
    assert rows[("noisy",)].warned_early == 0 and rows[("noisy",)].thresholds == (1.0,)
    assert rows[("early", "noisy")].warned_early == 4 and rows[("early", "noisy")].false_alarms == 0
    loose = {r.values: r for r in sweep(falls + done, 1.5, 2.5, [0.5], [0.0], [5], max_false_alarms=3)}
    assert loose[("early", "noisy")].warned_early == 4 and loose[("noisy",)].false_alarms == 3
    with pytest.raises(ValueError, match="at least one fall"):
        sweep(done, 1.5, 2.5, [0.5], [0.0], [5], 0)
