"""Small statistics for benchmark reports: Wilson intervals, paired sign and Wilcoxon signed-rank tests, and
the best of repeated timings."""

from __future__ import annotations

import math
import time
from collections.abc import Callable


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The 95 % Wilson score interval of a proportion (well behaved at 0 and n, unlike the normal one)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def sign_test(wins: int, losses: int) -> float:
    """Two-sided exact sign test p-value for paired outcomes (ties dropped)."""
    n = wins + losses
    if n == 0:
        return 1.0
    k = min(wins, losses)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2**n
    return min(1.0, 2 * tail)


def rate(successes: int, n: int) -> dict:
    lo, hi = wilson(successes, n)
    return {"k": successes, "n": n, "rate": successes / n if n else None, "ci95": [lo, hi]}


def wilcoxon_signed_rank(differences: list[float]) -> dict:
    """Two-sided exact Wilcoxon signed-rank test of paired differences (zeros dropped, tied |d| given
    their mean rank); the null distribution of W+ is counted exactly over the 2^n sign patterns.

    Returns n (non-zero differences), W+ and W- (rank sums of the positive and negative ones) and p.
    """
    d = [x for x in differences if x != 0]
    n = len(d)
    if n == 0:
        return {"n": 0, "w_plus": 0.0, "w_minus": 0.0, "p": 1.0}
    order = sorted(range(n), key=lambda i: abs(d[i]))
    ranks = [0.0] * n
    i = 0
    while i < n:
        j = i
        while j + 1 < n and abs(d[order[j + 1]]) == abs(d[order[i]]):
            j += 1
        for k in range(i, j + 1):
            ranks[order[k]] = (i + j) / 2 + 1  # mean of ranks i+1 .. j+1
        i = j + 1
    w_plus = float(sum(r for r, x in zip(ranks, d) if x > 0))
    w_minus = float(sum(r for r, x in zip(ranks, d) if x < 0))
    # doubled ranks are integers, so the distribution of 2 W+ is a subset-sum count
    doubled = [round(2 * r) for r in ranks]
    counts = [0] * (sum(doubled) + 1)
    counts[0] = 1
    for r in doubled:
        for s in range(len(counts) - 1, r - 1, -1):
            counts[s] += counts[s - r]
    low = round(2 * min(w_plus, w_minus))
    tail = sum(counts[: low + 1]) / 2**n
    return {"n": n, "w_plus": w_plus, "w_minus": w_minus, "p": min(1.0, 2 * tail)}


def paired_fractions(ref: dict[str, float], other: dict[str, float]) -> dict:
    """Paired comparison of per-task success fractions (the reference method's and another's) on the
    tasks both ran: tasks each wins, the sign test on them, and the Wilcoxon signed-rank test."""
    common = sorted(set(ref) & set(other))
    diffs = [ref[t] - other[t] for t in common]
    wins, losses = sum(x > 0 for x in diffs), sum(x < 0 for x in diffs)
    w = wilcoxon_signed_rank(diffs)
    return {"tasks": len(common), "ref_only": wins, "other_only": losses, "sign_test_p": sign_test(wins, losses),
            "wilcoxon_p": w["p"], "wilcoxon_w_plus": w["w_plus"], "wilcoxon_w_minus": w["w_minus"]}


def best_time(fn: Callable[..., object], repeats: int = 1) -> float:
    """The shortest wall time of ``repeats`` calls of ``fn``, in seconds: the least disturbed by other load."""
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return min(times)
