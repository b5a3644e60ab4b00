"""The boundary mismatch d between a predecessor's exit state and a successor's entry state.

d = sum over nu in {q, qd, h, v} of w_nu / (m_nu sigma_nu^2) ||dy_nu||^2 + w_c E_c, with
the root velocity compared in the aligned (heading) frame and E_c the confidence-weighted
mean foot-contact difference; a foot whose contact is unknown (confidence 0) on either
side is left out rather than counted as "no contact".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillmotion_composer.config import DEFAULT_COST, CostConfig


@dataclass(frozen=True, eq=False)
class BoundaryState:
    """The motion state at one frame, in a frame-independent form (velocity in the heading frame);
    ``skillmotion_io.motion.motion_state`` computes it, for loaded clips and for the library's profiles."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    height: float
    v_heading: np.ndarray  # (3,) root linear velocity in the heading frame
    contacts: np.ndarray  # (2,)
    confidence: np.ndarray  # (2,)


def contact_term(a: BoundaryState, b: BoundaryState) -> float:
    """Confidence-weighted mean |contact difference|; feet unknown on either side are omitted."""
    weight = a.confidence * b.confidence
    if weight.sum() <= 0:
        return 0.0
    return float(np.sum(weight * np.abs(a.contacts - b.contacts)) / weight.sum())


def mismatch(a: BoundaryState, b: BoundaryState, cfg: CostConfig = DEFAULT_COST) -> tuple[float, dict[str, float]]:
    """d and its terms for leaving at state ``a`` and entering at state ``b``."""
    n = a.q.shape[0]
    terms = {
        "q": cfg.w_q / (n * cfg.sigma_q**2) * float(np.sum((a.q - b.q) ** 2)),
        "qd": cfg.w_qd / (n * cfg.sigma_qd**2) * float(np.sum((a.qd - b.qd) ** 2)),
        "h": cfg.w_h / cfg.sigma_h**2 * (a.height - b.height) ** 2,
        "v": cfg.w_v / (3 * cfg.sigma_v**2) * float(np.sum((a.v_heading - b.v_heading) ** 2)),
        "c": cfg.w_c * contact_term(a, b),
    }
    return float(sum(terms.values())), terms


STATE_FIELDS = ("q", "qd", "height", "v_heading", "contacts", "confidence")


def stack_states(states: list[BoundaryState]) -> dict[str, np.ndarray]:
    """The states' fields stacked row by row (what ``mismatch_matrix`` compares)."""
    return {f: np.stack([np.atleast_1d(getattr(s, f)) for s in states]) for f in STATE_FIELDS}


def mismatch_matrix(exits: list[BoundaryState] | dict[str, np.ndarray],
                    entries: list[BoundaryState] | dict[str, np.ndarray],
                    cfg: CostConfig = DEFAULT_COST) -> np.ndarray:
    """d for every (exit, entry) pair, vectorised (the hot path of state-conditioned matching).

    Either side may be given already stacked (``stack_states``), so that a label's entry
    states are stacked once per library rather than once per boundary.
    """
    ea_all = exits if isinstance(exits, dict) else stack_states(exits)
    eb_all = entries if isinstance(entries, dict) else stack_states(entries)
    n = ea_all["q"].shape[1]
    out = np.zeros((ea_all["q"].shape[0], eb_all["q"].shape[0]))
    for attr, w, m, sigma in (("q", cfg.w_q, n, cfg.sigma_q), ("qd", cfg.w_qd, n, cfg.sigma_qd),
                              ("height", cfg.w_h, 1, cfg.sigma_h), ("v_heading", cfg.w_v, 3, cfg.sigma_v)):
        ea, eb = ea_all[attr], eb_all[attr]
        sq = (ea**2).sum(1)[:, None] + (eb**2).sum(1)[None, :] - 2 * ea @ eb.T
        out += w / (m * sigma**2) * np.maximum(sq, 0.0)
    ca, cb = ea_all["contacts"], eb_all["contacts"]
    wa, wb = ea_all["confidence"], eb_all["confidence"]
    weight = wa[:, None, :] * wb[None, :, :]
    diff = np.abs(ca[:, None, :] - cb[None, :, :])
    total = weight.sum(-1)
    out += cfg.w_c * np.where(total > 0, (weight * diff).sum(-1) / np.where(total > 0, total, 1.0), 0.0)
    return out
