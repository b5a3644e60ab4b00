"""Fit the transition-feasibility model (``skillmotion_composer.feasibility``) on recorded boundaries.

    python -m skillmotion_bench.feasibility_fit \\
        --rows bench/results/transition_model/boundaries_seed3.jsonl.gz \\
        --holdout bench/results/transition_model/boundaries_seed4.jsonl.gz \\
        --out composer/models/transition_feasibility.json --card bench/results/transition_model/MODEL_CARD.md

    python -m skillmotion_bench.feasibility_fit --tracker holosoma-wbt-ppo \\
        --rows bench/results/transition_model/boundaries_wbt_seeds0-3.jsonl.gz \\
        --holdout bench/results/transition_model/boundaries_wbt_seeds4-6.jsonl.gz \\
        --out composer/models/transition_feasibility.holosoma-wbt-ppo.json \\
        --card bench/results/transition_model/MODEL_CARD.holosoma-wbt-ppo.md

The rows come from ``python -m skillmotion_bench.boundary_rows`` over ``bench long-horizon`` records. A model
is one tracker's (``--tracker``: only its rows; trackers fail at boundaries differently). Only
perturbed episodes' reached boundaries train the model: the outcome is a fall between the transition's
start and two seconds into the next skill. The fit is an L2-penalised logistic regression by Newton's
method, its penalty chosen by five-fold cross-validation grouped by task (no task's boundaries on both
sides), on standardised features. The card records the sha256 of the rows,
the counts, the coefficients, the cross-validated AUC and Brier score, and, with ``--holdout``, the scores on
rows the fit never saw (another trial seed, another protocol).
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from skillmotion_composer.feasibility import FEATURES, KIND_OF, FeasibilityModel, PairState, features
from skillmotion_io.atomic import write_bytes_atomic
from skillmotion_io.checksums import file_sha256

OUTCOME = "survived_2s"
PENALTIES = (0.3, 1.0, 3.0, 10.0, 30.0, 100.0)
VERSION = "feasibility-1"


def refit_command(rows: Path, out: Path, holdout: Path | None = None, card: Path | None = None,
                  tracker: str | None = None) -> str:
    """The command that refits a model (recorded in its card), paths as given (relative to the repository)."""
    parts = ["python -m skillmotion_bench.feasibility_fit", f"--rows {rows}"]
    parts += [f"--tracker {tracker}"] if tracker else []
    parts += [f"--holdout {holdout}"] if holdout else []
    parts += [f"--out {out}"] + ([f"--card {card}"] if card else [])
    return " ".join(parts)


def read_rows(path: Path) -> list[dict[str, Any]]:
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as f:
        return [json.loads(line) for line in f if line.strip()]


def of_tracker(rows: list[dict[str, Any]], tracker: str | None) -> list[dict[str, Any]]:
    """The rows of ``tracker``'s episodes (all rows when None)."""
    return rows if tracker is None else [r for r in rows if r.get("tracker", "twist2") == tracker]


def fitted_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows a model learns from: perturbed episodes' boundaries that were reached."""
    return [r for r in rows if r["reached"] and r.get("perturb", "nominal") != "nominal"]


def training_set(rows: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Features, outcomes (1: fell) and task groups of the perturbed rows whose boundary was reached."""
    used = fitted_rows(rows)
    x = np.array([features(r["decision"], r["transition_s"], r["d"],
                           PairState(r["joint_speed_exit"], r["joint_speed_entry"], r["root_speed_exit"],
                                     r["root_speed_entry"])) for r in used])
    y = np.array([0.0 if r[OUTCOME] else 1.0 for r in used])
    groups = np.array([r["task_id"] for r in used])
    return x, y, groups


def fit_logistic(x: np.ndarray, y: np.ndarray, penalty: float, iterations: int = 50) -> np.ndarray:
    """Weights (intercept first) of the logistic regression of ``y`` on standardised ``x``, L2 on the slopes."""
    a = np.hstack([np.ones((len(x), 1)), x])
    w = np.zeros(a.shape[1])
    w[0] = np.log((y.mean() + 1e-6) / (1 - y.mean() + 1e-6))
    reg = np.full(a.shape[1], penalty)
    reg[0] = 0.0
    for _ in range(iterations):
        p = 1 / (1 + np.exp(-np.clip(a @ w, -50, 50)))
        grad = a.T @ (p - y) + reg * w
        hess = (a * (p * (1 - p))[:, None]).T @ a + np.diag(reg) + 1e-9 * np.eye(len(w))
        step = np.linalg.solve(hess, grad)
        w -= step
        if np.max(np.abs(step)) < 1e-8:
            break
    return w


def auc(y: np.ndarray, p: np.ndarray) -> float | None:
    """The area under the ROC curve (Mann-Whitney, ties half); None without both outcomes."""
    pos, neg = p[y == 1], p[y == 0]
    if not len(pos) or not len(neg):
        return None
    wins = (pos[:, None] > neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum()
    return float(wins / (len(pos) * len(neg)))


def scores(y: np.ndarray, p: np.ndarray) -> dict[str, Any]:
    return {"rows": int(len(y)), "falls": int(y.sum()), "auc": auc(y, p), "brier": float(np.mean((p - y) ** 2)),
            "brier_of_the_base_rate": float(np.mean((y.mean() - y) ** 2)) if len(y) else None}


def standardise(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean, scale = x.mean(axis=0), x.std(axis=0)
    return mean, np.where(scale > 1e-12, scale, 1.0)


def cross_validate(x: np.ndarray, y: np.ndarray, groups: np.ndarray, penalty: float, folds: int = 5
                   ) -> np.ndarray:
    """Out-of-fold predictions, folds made of whole tasks (assigned by a hash of the task id)."""
    fold = np.array([int(hashlib.sha256(g.encode()).hexdigest(), 16) % folds for g in groups])
    out = np.zeros(len(y))
    for k in range(folds):
        tr, te = fold != k, fold == k
        mean, scale = standardise(x[tr])
        w = fit_logistic((x[tr] - mean) / scale, y[tr], penalty)
        out[te] = 1 / (1 + np.exp(-np.clip(w[0] + ((x[te] - mean) / scale) @ w[1:], -50, 50)))
    return out


def log_loss(y: np.ndarray, p: np.ndarray) -> float:
    p = np.clip(p, 1e-9, 1 - 1e-9)
    return float(-np.mean(y * np.log(p) + (1 - y) * np.log(1 - p)))


def support(rows: list[dict[str, Any]]) -> dict[str, tuple[float, float]]:
    """Per transition kind, the shortest and longest seconds of synthetic reference among the rows the model
    is fitted on: the range where its duration terms were measured, outside which CHOREO does not offer an
    option it prices."""
    spans: dict[str, tuple[float, float]] = {}
    for r in fitted_rows(rows):
        k, t = KIND_OF[r["decision"]], float(r["transition_s"])
        lo, hi = spans.get(k, (t, t))
        spans[k] = (min(lo, t), max(hi, t))
    return dict(sorted(spans.items()))


def fit(rows: list[dict[str, Any]], rows_sha256: str, holdout: list[dict[str, Any]] | None = None,
        holdout_sha256: str | None = None, refit: str = "", tracker: str | None = None) -> FeasibilityModel:
    """The model fitted on ``rows`` (``tracker``'s only, when given), its penalty chosen by grouped
    cross-validation, with its card; ``refit`` is the command that made it."""
    rows = of_tracker(rows, tracker)
    holdout = None if holdout is None else of_tracker(holdout, tracker)
    if not rows:
        raise ValueError(f"no boundary rows{f' of tracker {tracker}' if tracker else ''} to fit on")
    x, y, groups = training_set(rows)
    if not 0 < y.sum() < len(y):
        raise ValueError(f"the {len(y)} reached perturbed boundaries need both outcomes to fit a model; "
                         f"they have {int(y.sum())} falls")
    cv = {lam: cross_validate(x, y, groups, lam) for lam in PENALTIES}
    best = min(PENALTIES, key=lambda lam: log_loss(y, cv[lam]))
    mean, scale = standardise(x)
    w = fit_logistic((x - mean) / scale, y, best)
    trackers = tuple(sorted({r["tracker"] for r in rows if r["reached"]}))
    model = FeasibilityModel(VERSION, trackers, float(w[0]), tuple(float(c) for c in w[1:]),
                             tuple(float(m) for m in mean), tuple(float(s) for s in scale), {})
    by_kind: dict[str, list[int]] = {}
    for r in fitted_rows(rows):
        k = by_kind.setdefault(r["decision"], [0, 0])
        k[0] += 1
        k[1] += not r[OUTCOME]
    card: dict[str, Any] = {
        "outcome": "a fall between the transition's start and 2 s into the next skill, given the boundary was reached",
        "training_rows_sha256": rows_sha256, "trained_on": {"rows": int(len(y)), "falls": int(y.sum()),
                                                           "profiles": sorted({r["perturb"] for r in rows}),
                                                           "trial_seeds": sorted({r["seed"] for r in rows}),
                                                           "by_decision": {k: {"rows": v[0], "falls": v[1]}
                                                                           for k, v in sorted(by_kind.items())}},
        "penalty": best, "penalties_tried": list(PENALTIES),
        "cross_validated": scores(y, cv[best]) | {"folds": 5, "grouped_by": "task"},
        "refit": refit,
    }
    if holdout is not None:
        hx, hy, _ = training_set(holdout)
        card["held_out"] = scores(hy, np.array([model.risk(v) for v in hx])) | {"rows_sha256": holdout_sha256}
    return FeasibilityModel(model.version, model.trackers, model.intercept, model.coef, model.mean, model.scale, card,
                            support(rows))


def card_markdown(model: FeasibilityModel, artifact: str) -> str:
    """The model card as a page: what it predicts, what it was fitted on, its scores, its coefficients."""
    c = model.card
    t, cv = c["trained_on"], c["cross_validated"]
    lines = [f"# Transition-feasibility model `{model.version}` for {', '.join(model.trackers)}", "",
             f"Artifact: `{artifact}`. Refit: `{c['refit']}`.", "",
             f"Predicts: {c['outcome']}, for {', '.join(model.trackers)} under perturbed execution. "
             "CHOREO uses it to price every option of a boundary's transition family when it composes for a "
             "perturbation profile and one of these trackers (`compose --conditions PROFILE`); elsewhere the prior "
             "(`prior-1`) prices them.", "",
             f"Fitted on {t['rows']} reached boundaries ({t['falls']} falls) of trial seed(s) "
             f"{', '.join(map(str, t['trial_seeds']))}, profile(s) {', '.join(t['profiles'])}; rows sha256 "
             f"`{c['training_rows_sha256']}`.", "", "| decision | boundaries | falls |", "|---|---|---|"]
    lines += [f"| {k} | {v['rows']} | {v['falls']} |" for k, v in t["by_decision"].items()]
    lines += ["", f"L2 penalty {c['penalty']:g} (chosen by {cv['folds']}-fold cross-validation grouped by "
              f"{cv['grouped_by']}, from {', '.join(f'{x:g}' for x in c['penalties_tried'])}).", "",
              "| score | rows | falls | AUC | Brier | Brier of the base rate |", "|---|---|---|---|---|---|"]
    for name, sc in (("cross-validated", cv), ("held out", c.get("held_out"))):
        if sc:
            auc_s = f"{sc['auc']:.3f}" if sc["auc"] is not None else "n/a"
            lines.append(f"| {name} | {sc['rows']} | {sc['falls']} | {auc_s} | {sc['brier']:.5f} | "
                         f"{sc['brier_of_the_base_rate']:.5f} |")
    if c.get("held_out"):
        lines += ["", f"Held-out rows sha256 `{c['held_out']['rows_sha256']}` (no row of them was used to fit)."]
    lines += ["", "Support (the transition lengths its records held; CHOREO does not offer an option outside "
              "them, since the duration terms would extrapolate):", "", "| kind | shortest (s) | longest (s) |",
              "|---|---|---|"]
    lines += [f"| {k} | {lo:.3f} | {hi:.3f} |" for k, (lo, hi) in model.support.items()]
    lines += ["", "| feature (standardised) | coefficient |", "|---|---|"]
    lines += [f"| {name} | {coef:+.3f} |" for name, coef in zip(FEATURES, model.coef)]
    edge = " (the largest tried: the records resolve little beyond the base rate)" \
        if c["penalty"] == max(c["penalties_tried"]) else ""
    lines += ["", f"{t['falls']} of the {t['rows']} reached boundaries it was fitted on were followed by a fall "
              f"({t['falls'] / max(t['rows'], 1):.1%}); penalty {c['penalty']:g}{edge}. The model separates kinds "
              "coarsely: read the scores before trusting small differences between options, which CHOREO treats "
              "as equal within `RiskConfig.tolerance`.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m skillmotion_bench.feasibility_fit", description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", type=Path, required=True, help="boundary rows (JSON lines, .gz allowed)")
    ap.add_argument("--holdout", type=Path, help="boundary rows the fit must not see, to score it on")
    ap.add_argument("--tracker", help="fit on this tracker's rows only (default: every row; a model is one "
                                      "tracker's, named in its artifact)")
    ap.add_argument("--out", type=Path, required=True, help="the model artifact to write (JSON)")
    ap.add_argument("--card", type=Path, help="also write the model card as Markdown here")
    args = ap.parse_args(argv)
    for path in (args.rows, args.holdout):
        if path is not None and not path.is_file():
            ap.error(f"{path}: no such file")
    holdout = read_rows(args.holdout) if args.holdout else None
    refit = refit_command(args.rows, args.out, args.holdout, args.card, args.tracker)
    try:
        model = fit(read_rows(args.rows), file_sha256(args.rows), holdout,
                    file_sha256(args.holdout) if args.holdout else None, refit, args.tracker)
    except ValueError as e:
        ap.error(f"{args.rows}: {e}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(args.out, (json.dumps(model.to_dict(), indent=1) + "\n").encode())
    if args.card:
        args.card.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(args.card, card_markdown(model, str(args.out)).encode())
    cv = model.card["cross_validated"]
    print(f"{args.out}: {cv['rows']} boundaries ({cv['falls']} falls), penalty {model.card['penalty']}, "
          f"cross-validated AUC {cv['auc']:.3f}, Brier {cv['brier']:.5f} (base rate {cv['brier_of_the_base_rate']:.5f})")
    for name, c in zip(FEATURES, model.coef):
        print(f"  {name:18s} {c:+.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
