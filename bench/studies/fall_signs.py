"""Could any recorded sign warn early enough? Each value, and each pair together, swept over thresholds.

    python bench/studies/fall_lead.py --records bench/out/long_horizon_sim2real_x3/records.jsonl --falls 22 \
        --completed 120 --save bench/out/fall_lead_runs.json
    python bench/studies/fall_signs.py --load bench/out/fall_lead_runs.json --lead 1.5 --false-alarms 10

Settling catches a fall when it takes over early enough (``recovery_trial --lead``), so what a
predictor needs is a sign that warns that early in the falls and rarely in the runs the tracker
completes. The runs ``fall_lead --save`` records carry, per control step, the predictor's
values and the tracking values of ``fall_calibration.tracking_values``. Here every value alone,
and every pair of values both above their thresholds, is judged at thresholds taken from the
completed runs' own distribution (the ``--quantiles`` of each value over all their steps), low-passed
with each ``--taus`` time constant and held for each ``--holds`` number of steps. A fall counts as
warned early when the first warning comes between ``--lead`` and ``--lead`` plus ``--window``
seconds before its fall condition began (a much earlier warning is in another skill). Printed per
sign: its best setting with at most ``--false-alarms`` completed runs warned, i.e. the most falls
warned early. The search picks thresholds on the very runs it reports, so its counts are an upper
bound for these signs on these runs, not a predictor's expected performance.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fall_lead import onset

SKIPPED = ("condition", "unsupported_s")  # the fall condition itself; a duration, not a level


@dataclass(frozen=True)
class SignResult:
    """The best setting found for one sign (a value, or two values that must both exceed theirs)."""

    values: tuple[str, ...]
    thresholds: tuple[float, ...]
    tau_s: float
    hold_steps: int
    warned_early: int
    falls: int
    false_alarms: int
    completed: int

    def to_dict(self) -> dict[str, Any]:
        return {"values": list(self.values), "thresholds": [round(t, 4) for t in self.thresholds],
                "tau_s": self.tau_s, "hold_steps": self.hold_steps, "warned_early": self.warned_early,
                "falls": self.falls, "false_alarms": self.false_alarms, "completed": self.completed}


def low_pass(x: np.ndarray, tau_s: float, dt: float) -> np.ndarray:
    """First-order low-pass of ``x`` (time constant ``tau_s``; 0: ``x`` itself), started at its first value."""
    if tau_s <= 0 or len(x) == 0:
        return x
    a, y, acc = dt / (tau_s + dt), np.empty_like(x), float(x[0])
    for i, v in enumerate(x):
        acc += a * (float(v) - acc)
        y[i] = acc
    return y


def first_held(mask: np.ndarray, hold: int) -> int | None:
    """The first step of the first run of ``hold`` consecutive True steps, or None."""
    if len(mask) < hold:
        return None
    held = np.convolve(mask.astype(np.int32), np.ones(hold, dtype=np.int32), mode="valid") >= hold
    k = int(np.argmax(held))
    return k if held[k] else None


def sweep(runs: list[dict[str, Any]], lead_s: float, window_s: float, quantiles: list[float], taus: list[float],
          holds: list[int], max_false_alarms: int, pairs: bool = True, dt: float = 0.02) -> list[SignResult]:
    """Per sign, its setting with the most falls warned early among those warning at most ``max_false_alarms``
    completed runs (module docstring); signs with no such setting are left out. Best first."""
    falls = [r for r in runs if not r["completed"]]
    done = [r for r in runs if r["completed"]]
    if not falls or not done:
        raise ValueError("fall signs: the runs need at least one fall and one completed run")
    names = sorted(k for k in falls[0]["series"][0] if k not in SKIPPED)
    onsets = [onset(r["series"]) for r in falls]
    signs = [(n,) for n in names] + (list(itertools.combinations(names, 2)) if pairs else [])
    out = []
    for tau in taus:
        series = {id(r): {n: low_pass(np.array([s[n] for s in r["series"]], dtype=float), tau, dt) for n in names}
                  for r in runs}
        levels = {n: np.quantile(np.concatenate([series[id(r)][n] for r in done]), quantiles) for n in names}
        for sign in signs:
            for thresholds in itertools.product(*(levels[n] for n in sign)):
                masks = {id(r): np.logical_and.reduce([series[id(r)][n] > t for n, t in zip(sign, thresholds)])
                         for r in runs}
                for hold in holds:
                    alarms = sum(1 for r in done if first_held(masks[id(r)], hold) is not None)
                    if alarms > max_false_alarms:
                        continue
                    early = 0
                    for r, k_on in zip(falls, onsets):
                        k = first_held(masks[id(r)], hold)
                        early += k is not None and lead_s - 1e-9 <= (k_on - k) * dt <= lead_s + window_s + 1e-9
                    out.append(SignResult(sign, tuple(float(t) for t in thresholds), tau, hold, early, len(falls),
                                          alarms, len(done)))
    best: dict[tuple[str, ...], SignResult] = {}
    for found in out:
        b = best.get(found.values)
        if b is None or (found.warned_early, -found.false_alarms) > (b.warned_early, -b.false_alarms):
            best[found.values] = found
    return sorted(best.values(), key=lambda x: (-x.warned_early, x.false_alarms, x.values))


def floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python bench/studies/fall_signs.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--load", type=Path, required=True, help="runs saved by python bench/studies/fall_lead.py --save")
    ap.add_argument("--lead", type=float, default=1.5, help="the least lead (s) before the fall condition (default 1.5)")
    ap.add_argument("--window", type=float, default=2.5, help="... and at most this much more (s; default 2.5)")
    ap.add_argument("--false-alarms", type=int, default=10, help="completed runs a sign may warn (default 10)")
    ap.add_argument("--quantiles", default="0.95,0.98,0.99,0.995,0.999",
                    help="threshold levels: quantiles of each value over the completed runs' steps")
    ap.add_argument("--taus", default="0,0.2,0.5", help="low-pass time constants (s) to try")
    ap.add_argument("--holds", default="5,10", help="steps a sign must hold")
    ap.add_argument("--singles", action="store_true", help="single values only, no pairs (faster)")
    ap.add_argument("--top", type=int, default=12, help="rows to print (default 12)")
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    args = ap.parse_args(argv)
    if not args.load.is_file():
        ap.error(f"--load {args.load}: no such file")
    try:
        quantiles, taus, holds = floats(args.quantiles), floats(args.taus), [int(x) for x in floats(args.holds)]
    except ValueError as exc:
        ap.error(f"--quantiles, --taus and --holds are comma-separated numbers: {exc}")
    if not all(0 < q < 1 for q in quantiles) or any(t < 0 for t in taus) or any(h < 1 for h in holds) or args.lead < 0:
        ap.error("quantiles lie in (0, 1), time constants and the lead are >= 0, holds are >= 1 step")
    try:
        runs = json.loads(args.load.read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        ap.error(f"--load {args.load}: not JSON ({exc})")
    try:
        rows = sweep(runs, args.lead, args.window, quantiles, taus, holds, args.false_alarms, pairs=not args.singles)
    except (ValueError, KeyError, IndexError, TypeError) as exc:
        ap.error(f"--load {args.load}: not runs recorded by fall_lead.py --save ({exc})")
    if args.json:
        print(json.dumps({"load": str(args.load), "lead_s": args.lead, "window_s": args.window,
                          "max_false_alarms": args.false_alarms, "signs": [r.to_dict() for r in rows]}))
        return 0
    print(f"| sign | thresholds | low-pass (s) | hold (steps) | falls warned {args.lead:g}-{args.lead + args.window:g} s "
          "early | completed runs warned |")
    print("|---|---|---|---|---|---|")
    for r in rows[:args.top]:
        print(f"| {' and '.join(r.values)} | {', '.join(f'{t:.3g}' for t in r.thresholds)} | {r.tau_s:g} | "
              f"{r.hold_steps} | {r.warned_early}/{r.falls} | {r.false_alarms}/{r.completed} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
