"""One CHOREO boundary: rank every (exit, asset, entry) candidate, build and check the best in bulk.

Candidates are ranked by the boundary mismatch d plus the execution evidence the
successor carries for the configured tracker, or for its routed tracker when several are
offered (``skillmotion_composer.evidence``), over entry
frames where the robot is supported (``skillmotion_composer.entry``). The CHOREO paper's rule then picks
the transition of each candidate in ranked order: a quintic seam when d < delta, else
a standing bridge. Seams are built for hundreds of candidates at once, at several
durations, bent smoothly away from joint stops, and judged by what they add beyond
their endpoints (``skillmotion_composer.validation``). The first candidate whose transition passes
wins. When none passes, the least-violating one is used and the boundary says so: a
plan that plain concatenation can compose is never refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from itertools import groupby
from operator import itemgetter

import numpy as np

from skillmotion_composer.clip import Clip
from skillmotion_composer.config import ComposerConfig
from skillmotion_composer.cost import mismatch, mismatch_matrix, stack_states
from skillmotion_composer.entry import (
    supported_entries,
    supported_entries_of,
    supported_entry,
    supported_frames,
)
from skillmotion_composer.evidence import ExecutionEvidence, offstart_penalties, predicted_error, route
from skillmotion_composer.feasibility import PairState, features, model_for
from skillmotion_composer.seams import quintic_seams, seam_durations
from skillmotion_composer.transition_risk import PriorRiskModel, choose_option, option_seconds
from skillmotion_composer.transitions import QUINTIC_PEAK_SPEED, FamilyBuilder, TransitionOption
from skillmotion_composer.validation import JointBounds, bend_into_limits, check_batch

MAX_REJECTED_RECORDED = 8


@dataclass(frozen=True)
class SeamPlan:
    """A checked joint-space seam: its duration and what it breaks (0: nothing)."""

    duration_s: float
    excess: float
    problems: tuple[str, ...]


@dataclass(frozen=True)
class Choice:
    """The transition chosen for one boundary, with why."""

    exit_frame: int
    clip: Clip
    entry_frame: int
    d: float
    terms: dict[str, float]
    decision: str  # seam | bridge | blend | cut
    score: float
    evidence: dict[str, float]
    seam_s: tuple[float, ...]  # seam: (T,); bridge: (T_in, T_out); blend, cut: ()
    warnings: tuple[str, ...] = ()
    rejected: tuple[str, ...] = field(default=())
    half_life_s: float | None = None  # blend: the offset's half-life
    risk: float | None = None  # the estimated probability of failing at this boundary (``skillmotion_composer.transition_risk``)
    risk_source: str | None = None  # which model estimated it, for which conditions and tracker
    family: tuple[Choice, ...] = ()  # the pair's other transitions, least risky first (for verification by draws)


class SeamChecker:
    """Builds and checks joint-space quintics between many endpoint pairs at once."""

    def __init__(self, bounds: JointBounds, cfg: ComposerConfig, fps: float) -> None:
        self.bounds, self.cfg, self.fps = bounds, cfg, fps

    def durations(self, qa: np.ndarray, qb: np.ndarray, ha: np.ndarray, hb: np.ndarray) -> np.ndarray:
        s = self.cfg.seam
        return seam_durations(np.abs(qa - qb).max(axis=1), ha - hb, np.zeros(len(qa)), min_s=s.min_s, max_s=s.max_s,
                              joint_speed=s.joint_speed, height_speed=s.height_speed, planar_speed=s.planar_speed)

    def frames(self, a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...], n: int) -> np.ndarray:
        """(P, n + 1, J) seam frames with both endpoints, saturated at the widened joint limits."""
        (qa, qda, qdda), (qb, qdb, qddb) = a, b
        inner = quintic_seams(qa, qda, qdda, qb, qdb, qddb, n, self.fps)
        inner = bend_into_limits(inner, np.stack([qa, qb], axis=1), self.bounds, self.cfg.search.saturation_knee)
        return np.concatenate([qa[:, None], inner, qb[:, None]], axis=1)

    def check(self, a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...], heights: tuple[np.ndarray, np.ndarray]
              ) -> list[SeamPlan]:
        """For each pair, the first duration (nominal, then stretched) whose seam passes, else the least bad."""
        P = len(a[0])
        nominal = self.durations(a[0], b[0], *heights)
        best: list[SeamPlan | None] = [None] * P
        if not self.cfg.bridge_validation:
            return [SeamPlan(float(t), 0.0, ()) for t in nominal]
        qd_ends = np.stack([a[1], b[1]], axis=1)
        qdd_ends = np.stack([a[2], b[2]], axis=1)
        todo = np.arange(P)
        for factor in self.cfg.search.stretch:
            if not len(todo):
                break
            n_frames = np.maximum(np.round(nominal[todo] * factor * self.fps).astype(int), 1)
            still = []
            for n in np.unique(n_frames):
                idx = todo[n_frames == n]
                q = self.frames(tuple(x[idx] for x in a), tuple(x[idx] for x in b), int(n))
                for p, res in zip(idx, check_batch(q, qd_ends[idx], qdd_ends[idx], self.fps, self.bounds,
                                                   self.cfg.bounds)):
                    plan = SeamPlan(float(n) / self.fps, res.excess, res.problems)
                    cur = best[p]
                    if cur is None or plan.excess < cur.excess:
                        best[p] = plan
                    if not res.ok:
                        still.append(p)
            todo = np.array(sorted(still), dtype=int)
        return [b for b in best if b is not None]


def _joint_state(clip: Clip, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return clip.q[frames], clip.qd[frames], clip.qdd[frames]


def _entry_states(entries: list[tuple[Clip, int]]) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """Joint position, velocity and acceleration (each (P, J)) and root height (P,) at each entry
    (from the boundary profiles of clips not read yet)."""
    states = [c.state(f) for c, f in entries]
    joints = tuple(np.stack(x) for x in zip(*((s.q, s.qd, s.qdd) for s in states)))
    return joints, np.array([s.height for s in states])


def _runs(entries: list[tuple[Clip, int]]) -> list[tuple[Clip, tuple[int, ...]]]:
    """Consecutive entries of one clip, as (clip, frames)."""
    return [(c, tuple(b for _, b in run)) for c, run in groupby(entries, key=itemgetter(0))]


def standing_frames(cfg: ComposerConfig, stand: Clip) -> int:
    """Frames of the standing asset a bridge holds (``bridge.stand_s``, within the asset)."""
    return min(max(int(round(cfg.bridge.stand_s * stand.fps)), 1), stand.n)


class BoundarySearch:
    """Chooses the transition out of ``placed`` (its clip left at one of ``exits``) into ``label``."""

    def __init__(self, cfg: ComposerConfig, bounds: JointBounds, standing: Clip | None) -> None:
        self.cfg, self.bounds, self.standing = cfg, bounds, standing
        self._evidence: dict[str, ExecutionEvidence] = {}
        self._penalty: dict[str, dict[str, float]] = {}
        self._entry_penalty: dict[tuple[str, tuple[int, ...]], tuple[list[float], list[dict[str, float]]]] = {}

    def _route(self, clip: Clip) -> None:
        if clip.id not in self._evidence:
            ev, terms = route(clip, self.cfg.trackers, self.cfg.evidence,
                              lambda: predicted_error(clip, self.cfg.evidence), self.cfg.conditions)
            self._evidence[clip.id], self._penalty[clip.id] = ev, terms

    def evidence(self, clip: Clip) -> ExecutionEvidence:
        """The evidence the asset is ranked by: its routed tracker's (``--tracker``'s without routing)."""
        self._route(clip)
        return self._evidence[clip.id]

    def tracker_of(self, clip: Clip) -> str:
        """The tracker that executes the asset (the CHOREO paper's k_i)."""
        return self.evidence(clip).tracker

    def asset_terms(self, clip: Clip) -> dict[str, float]:
        """The asset's evidence penalty by term (the kinematic prior where it has no evidence)."""
        self._route(clip)
        return self._penalty[clip.id]

    def entry_penalties(self, runs: list[tuple[Clip, tuple[int, ...]]]) -> tuple[np.ndarray, list[dict[str, float]]]:
        """Evidence penalty of each (clip, entry frame) of ``runs`` (``_runs``), with its terms (per clip and
        frames once; the off-start terms of clips that share start frames and rate in one pass)."""
        todo: dict[tuple[tuple[int, ...], float], list[tuple[Clip, tuple[int, ...]]]] = {}
        for c, frames in runs:
            if (c.id, frames) not in self._entry_penalty:
                todo.setdefault((self.evidence(c).start_frames, c.fps), []).append((c, frames))
        for group in todo.values():
            c0 = group[0][0]
            offs = offstart_penalties(self.evidence(c0), np.fromiter((b for _, fr in group for b in fr), dtype=np.int64),
                                      c0.fps, self.cfg.evidence).tolist()
            k = 0
            for c, frames in group:
                t = self.asset_terms(c)
                base = sum(t.values())
                mine = offs[k:k + len(frames)]
                k += len(frames)
                # each entry's terms summed one by one, the off-start one last
                self._entry_penalty[(c.id, frames)] = ([base + off if off > 0 else base for off in mine],
                                                       [{**t, "off_start": off} if off > 0 else t for off in mine])
        out: list[float] = []
        terms: list[dict[str, float]] = []
        for c, frames in runs:
            vals, ts = self._entry_penalty[(c.id, frames)]
            out.extend(vals)
            terms.extend(ts)
        return np.array(out, dtype=np.float64), terms

    def _stacked(self, runs: list[tuple[Clip, tuple[int, ...]]]) -> dict[str, np.ndarray]:
        """The entry states stacked, from per-clip stacks cached on the clips (their boundary profiles)."""
        groups: list[dict[str, np.ndarray]] = []
        for c, frames in runs:
            key = ("entry_states", frames)
            if key not in c.cache:
                c.cache[key] = c.entry_stack() if frames == c.entry_frames else \
                    stack_states([c.state(b) for b in frames])
            groups.append(c.cache[key])
        return {f: np.concatenate([g[f] for g in groups]) for f in groups[0]}

    def _enterable(self, runs: list[tuple[Clip, tuple[int, ...]]]) -> np.ndarray:
        """Per entry: supported, or the clip's first entry candidate."""
        parts = []
        supported_entries_of([c for c, frames in runs if frames == c.entry_frames], self.cfg.entry)
        for c, frames in runs:
            if frames == c.entry_frames:
                parts.append(supported_entries(c, self.cfg.entry) | (c.profile.frames == frames[0]))
            else:
                parts.append(np.array([supported_entry(c, b, self.cfg.entry) or b == c.entry_frames[0]
                                       for b in frames], dtype=bool))
        return np.concatenate(parts)

    def rank(self, prev: Clip, exits: list[int], entries: list[tuple[Clip, int]]
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, float]]]:
        """Candidate order (flat indices over exits x entries), d and score matrices, entry penalty terms."""
        cfg = self.cfg
        runs = _runs(entries)
        d = mismatch_matrix([prev.state(a) for a in exits], self._stacked(runs), cfg.cost)
        if not cfg.continuity:  # ranking without the weighted costs: latest exit, default entry, in order
            order = np.array([i * len(entries) + j for i in reversed(range(len(exits))) for j in range(len(entries))])
            return order, d, d.copy(), [{} for _ in entries]
        pen, pen_terms = self.entry_penalties(runs)
        score = d + pen[None, :]
        sup_exit = supported_frames(prev, cfg.entry)[exits]
        sup_entry = self._enterable(runs)
        allowed = sup_entry[None, :] | ~sup_exit[:, None]  # unsupported entries only from unsupported exits
        masked = np.where(allowed, score, np.inf)
        if not np.isfinite(masked).any():
            masked = score
        order = np.argsort(masked, axis=None, kind="stable")
        order = order[np.isfinite(masked.ravel()[order])]
        return order, d, score, pen_terms

    def choose(self, prev: Clip, exits: list[int], entries: list[tuple[Clip, int]], want: int = 1) -> list[Choice]:
        """The first ``want`` ranked candidates whose transitions pass (distinct successor assets), else
        the least-violating one alone."""
        cfg = self.cfg
        order, d, score, pen_terms = self.rank(prev, exits, entries)
        n_e = len(entries)
        k_seam = order[:cfg.search.seam_candidates]
        pairs = [divmod(int(f), n_e) for f in k_seam]
        ex = np.array([exits[i] for i, _ in pairs])
        seam_plans = self._seams(prev, ex, [entries[j] for _, j in pairs])
        bridge_in, bridge_out = self._bridges(prev, exits, entries, {j for _, j in pairs[:cfg.search.bridge_candidates]})
        rejected: list[str] = []
        fallback: tuple[float, int, str, tuple[float, ...]] | None = None
        found: list[Choice] = []
        for rank, (i, j) in enumerate(pairs):
            c, b = entries[j]
            if any(f.clip is c for f in found):
                continue
            wants_bridge = d[i, j] >= cfg.delta and self.standing is not None
            times: tuple[float, ...]
            if wants_bridge:
                if rank >= cfg.search.bridge_candidates:
                    continue
                pin, pout = bridge_in[i], bridge_out[j]
                excess, problems, times = pin.excess + pout.excess, pin.problems + pout.problems, \
                    (pin.duration_s, pout.duration_s)
            else:
                plan = seam_plans[rank]
                excess, problems, times = plan.excess, plan.problems, (plan.duration_s,)
            decision = "bridge" if wants_bridge else "seam"
            if not problems:
                found.append(self._choice(prev, exits[i], c, b, d[i, j], score[i, j], pen_terms[j], decision, times,
                                          list(rejected)))
                if len(found) >= want:
                    break
                continue
            if len(rejected) < MAX_REJECTED_RECORDED:
                rejected.append(f"{decision} {prev.id}@{exits[i]} -> {c.id}@{b}: {problems[0]}")
            if fallback is None or excess < fallback[0]:
                fallback = (excess, rank, decision, times)
        if found:
            return [self.by_risk(prev, ch, bridge_in, bridge_out, exits, entries) for ch in found]
        assert fallback is not None, "a boundary always has at least one candidate"
        excess, rank, decision, times = fallback
        i, j = pairs[rank]
        c, b = entries[j]
        warning = (f"no candidate transition passed validation ({len(pairs)} checked); using the least-violating "
                   f"{decision} (violation score {excess:.3f})")
        ch = self._choice(prev, exits[i], c, b, d[i, j], score[i, j], pen_terms[j], decision, times, rejected,
                          (warning,))
        return [self.by_risk(prev, ch, bridge_in, bridge_out, exits, entries)]

    def by_risk(self, prev: Clip, ch: Choice, bridge_in: dict[int, SeamPlan], bridge_out: dict[int, SeamPlan],
                exits: list[int], entries: list[tuple[Clip, int]]) -> Choice:
        """The choice with the transition of least estimated risk for its splice pair, under the declared
        conditions, from the whole family (``skillmotion_composer.transitions``): the paper's choice unless another is
        safer by more than the tolerance."""
        cfg, fps, c, b = self.cfg, prev.fps, ch.clip, ch.entry_frame
        tracker = self.tracker_of(c)
        fitted = model_for(cfg.conditions, tracker) if cfg.risk.fitted else None
        builder = FamilyBuilder(self.bounds, cfg.family, cfg.bounds, cfg.search.saturation_knee, fps)
        a = tuple(x[0] for x in _joint_state(prev, np.array([ch.exit_frame])))
        e = (c.q[b], c.qd[b], c.qdd[b])
        paper_n: tuple[int, ...] = (int(round(ch.seam_s[0] * fps)),) if ch.decision == "seam" else ()
        fallback = fitted is not None and ch.decision == "bridge"
        if fallback:  # the seam the paper's rule would have used below delta, the fitted model's fallback
            plan = SeamChecker(self.bounds, cfg, fps).check(tuple(x[None] for x in a), tuple(x[None] for x in e),
                                                             (prev.pos[[ch.exit_frame], 2], c.pos[[b], 2]))[0]
            paper_n = (max(int(round(plan.duration_s * fps)), 2),)
        options = [builder.cut(a, e, ch.d), *builder.blends(a, (c.q[b:], c.qd[b:], c.qdd[b:]), ch.d),
                   *builder.seams(a, e, ch.d, cfg.seam.max_s * max(cfg.search.stretch), paper_n)]
        paper_seam = next((k for k, o in enumerate(options) if o.kind == "seam"
                           and o.seam_s == (paper_n[0] / fps,)), None) if fallback else None
        bridge = self._bridge_option(prev, ch, bridge_in, bridge_out, exits, entries)
        if bridge is not None:
            options.append(bridge)
        if ch.decision == "seam":
            preferred = next(k for k, o in enumerate(options) if o.kind == "seam" and o.seam_s == (paper_n[0] / fps,))
        else:  # the paper bridged: its bridge is the last option
            assert bridge is not None, "a bridge the paper chose is a family member"
            preferred = len(options) - 1
        stand_s = cfg.bridge.stand_s
        if fitted is not None:
            pair = PairState.of(prev.qd[ch.exit_frame], prev.vel[ch.exit_frame], c.qd[b], c.vel[b])
            seconds = [option_seconds(o, stand_s, fps) for o in options]
            risks = [fitted.risk(features(o.kind, t, ch.d, pair)) for o, t in zip(options, seconds)]
            offered = [fitted.offers(o.kind, t) for o, t in zip(options, seconds)]
            source = fitted.source(cfg.conditions, tracker)
        else:
            model = PriorRiskModel(cfg.risk, cfg.conditions, tracker)
            risks = [model.estimate(o, stand_s if o.kind == "bridge" else 0.0).risk for o in options]
            offered = [True] * len(options)
            source = model.source
        k = choose_option(options, risks, preferred, cfg.risk.tolerance, least_risk=fitted is not None,
                          second=paper_seam, offered=offered)

        def as_choice(i: int) -> Choice:
            if i == preferred:
                return replace(ch, risk=risks[i], risk_source=source)
            o = options[i]
            return replace(ch, decision=o.kind, seam_s=o.seam_s, half_life_s=o.half_life_s, risk=risks[i],
                           risk_source=source)

        others = sorted((i for i, o in enumerate(options) if i != k and o.ok and offered[i]), key=lambda i: (risks[i], i))
        return replace(as_choice(k), family=tuple(as_choice(i) for i in others[:max(cfg.verify.options - 1, 0)]))

    def _bridge_option(self, prev: Clip, ch: Choice, bridge_in: dict[int, SeamPlan], bridge_out: dict[int, SeamPlan],
                       exits: list[int], entries: list[tuple[Clip, int]]) -> TransitionOption | None:
        """The standing bridge of the choice's pair as a family member (None: no standing asset, or the pair was
        ranked too low for its bridge to be built); its times are the chosen ones when the paper bridged."""
        stand = self.standing
        i = exits.index(ch.exit_frame)
        j = next((j for j, (k, f) in enumerate(entries) if k is ch.clip and f == ch.entry_frame), None)
        if stand is None or j is None or i not in bridge_in or j not in bridge_out:
            return None
        pin, pout = bridge_in[i], bridge_out[j]
        last = standing_frames(self.cfg, stand) - 1
        vel = np.where(np.isfinite(self.bounds.velocity), self.bounds.velocity, np.inf)
        peak = max(float(np.max(QUINTIC_PEAK_SPEED * np.abs(prev.q[ch.exit_frame] - stand.q[0]) / vel)) / pin.duration_s,
                   float(np.max(QUINTIC_PEAK_SPEED * np.abs(stand.q[last] - ch.clip.q[ch.entry_frame]) / vel))
                   / pout.duration_s)
        times = (ch.seam_s[0], ch.seam_s[1]) if ch.decision == "bridge" else (pin.duration_s, pout.duration_s)
        return TransitionOption("bridge", times, None, times[0] + times[1], ch.d, peak, pin.excess + pout.excess,
                                pin.problems + pout.problems)

    def _choice(self, prev: Clip, exit_frame: int, c: Clip, b: int, d: float, score: float, pen: dict[str, float],
                decision: str, times: tuple[float, ...], rejected: list[str],
                warnings: tuple[str, ...] = ()) -> Choice:
        if decision == "seam" and d >= self.cfg.delta and self.standing is None:
            warnings = warnings + (f"d = {d:.2f} >= delta calls for a standing bridge, but the library has no "
                                   "standing asset: a seam was used ('skillmotion library add-standing LIB' "
                                   "enables bridges)",)
        return Choice(exit_frame=exit_frame, clip=c, entry_frame=b, d=float(d), terms=mismatch(prev.state(exit_frame), c.state(b), self.cfg.cost)[1],
                      decision=decision, score=float(score), evidence=dict(pen), seam_s=times, warnings=warnings,
                      rejected=tuple(rejected))

    def _seams(self, prev: Clip, exits: np.ndarray, entries: list[tuple[Clip, int]]) -> list[SeamPlan]:
        if not entries:
            return []
        b, hb = _entry_states(entries)
        return SeamChecker(self.bounds, self.cfg, prev.fps).check(_joint_state(prev, exits), b, (prev.pos[exits, 2], hb))

    def _bridges(self, prev: Clip, exits: list[int], entries: list[tuple[Clip, int]], wanted: set[int]
                 ) -> tuple[dict[int, SeamPlan], dict[int, SeamPlan]]:
        """Seams into standing from each exit, and out of standing into each wanted entry."""
        stand = self.standing
        if stand is None:
            return {}, {}
        checker = SeamChecker(self.bounds, self.cfg, prev.fps)
        ex = np.array(exits)
        s0 = np.zeros(len(ex), dtype=int)
        into = checker.check(_joint_state(prev, ex), _joint_state(stand, s0), (prev.pos[ex, 2], stand.pos[s0, 2]))
        js = sorted(wanted)
        if not js:
            return dict(enumerate(into)), {}
        last = np.full(len(js), standing_frames(self.cfg, stand) - 1)
        b, hb = _entry_states([entries[j] for j in js])
        out = checker.check(_joint_state(stand, last), b, (stand.pos[last, 2], hb))
        return dict(enumerate(into)), dict(zip(js, out))
