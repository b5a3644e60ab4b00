"""Compose a plan into one executable reference: CHOREO and its four baselines, one interface.

For each boundary the method chooses the splice pair (exit frame of the predecessor,
asset and entry frame of the successor) and the transition:

* ``choreo``: state-conditioned entry matching over every asset with the label, every
  feasible exit and every supported entry frame, ranked by the boundary mismatch d plus
  the execution evidence for the configured tracker (or, routed, for each asset's
  best-evidenced tracker: ``config.RoutingConfig``); d < delta: a quintic seam whose
  length grows with the gap, else a standing bridge (quintic into standing, stand,
  quintic out); transitions are built for hundreds of candidates at once and judged by
  what they add beyond their endpoints (``skillmotion_composer.choreo``). It never refuses a plan
  that plain concatenation composes: failing everything, it takes the least-violating
  candidate and records a warning. For the chosen splice pair it then weighs the whole
  transition family (a cut, inertialization blends, quintic seams from the shortest the
  joint limits allow, the standing bridge: ``skillmotion_composer.transitions``) by estimated risk under
  the declared conditions (``ComposerConfig.conditions``; ``skillmotion_composer.transition_risk``):
  nominally the paper's choice stands, perturbed the least risky one is taken.
* ``direct``: plain concatenation (last frame, then first frame).
* ``hermite``: a cubic Hermite seam over a fixed window at every boundary.
* ``stand-bridge``: a standing bridge with fixed 0.5 s quintics at every boundary.
* ``motion-matching``: a feature search over the frames of the label's assets (pose,
  velocity, future root path) for the best entry, then a short inertialization blend.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from skillmotion_composer.choreo import BoundarySearch, Choice, standing_frames
from skillmotion_composer.clip import Clip
from skillmotion_composer.config import DEFAULT_CONFIG, ComposerConfig
from skillmotion_composer.cost import mismatch
from skillmotion_composer.errors import CompositionError
from skillmotion_composer.evidence import feasible_exits
from skillmotion_composer.program import (
    Piece,
    Placed,
    Program,
    blend_piece,
    inertialization_piece,
    place_after,
    place_first,
    seam_piece,
    skill_piece,
)
from skillmotion_composer.transition_verifier import DrawVerifier, TransitionVerifier
from skillmotion_composer.transitions import FamilyBuilder, blend_frames
from skillmotion_composer.validation import JointBounds, bend_into_limits, widened_limits
from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.model import Trajectory
from skillmotion_io.model.composition import CompositionBoundary, CompositionSegment

METHODS = ("choreo", "direct", "hermite", "stand-bridge", "motion-matching")
MM_FUTURE_S = (0.33, 0.67, 1.0)  # motion matching's future root samples
MM_MAX_START = 0.5  # motion matching may enter at most this far (fraction) into a clip


@dataclass(frozen=True)
class ComposeResult:
    trajectory: Trajectory
    segments: tuple[CompositionSegment, ...]
    boundaries: tuple[CompositionBoundary, ...]
    chosen: tuple[str, ...]  # asset ids, one per plan step


class Composer:
    def __init__(self, clips: dict[str, list[Clip]], *, standing: Clip | None, profile: str,
                 config: ComposerConfig = DEFAULT_CONFIG, method: str = "choreo",
                 verifier: TransitionVerifier | None = None) -> None:
        if method not in METHODS:
            raise CompositionError(f"unknown method {method!r}; known: {', '.join(METHODS)}", field="method")
        self.clips = {label: sorted(cs, key=lambda c: c.id) for label, cs in clips.items()}
        self.standing = standing
        self.profile = get_profile(profile)
        self.cfg = config
        self.method = method
        self._search: BoundarySearch | None = None
        self.verifier = verifier if config.verify.candidates > 0 or config.verify.draws > 0 else None

    def search(self, names: tuple[str, ...]) -> BoundarySearch:
        if self._search is None:
            self._search = BoundarySearch(self.cfg, JointBounds.of(self.profile, names), self.standing)
        return self._search

    # ------------------------------------------------------------------ selection
    def _first(self, label: str, names: tuple[str, ...]) -> tuple[Clip, int]:
        """The first skill's asset: the easiest for the tracker, and the closest to standing when there is
        a standing asset; entered at its first frame (the robot starts at rest there)."""
        clips = self.clips[label]
        if not (self.cfg.compatibility and self.method == "choreo"):
            return clips[0], clips[0].entry_frames[0]
        search = self.search(names)
        stand = self.standing.state(0) if self.standing is not None else None

        def cost(c: Clip) -> float:
            pen = sum(search.asset_terms(c).values())
            return pen + (mismatch(stand, c.state(c.entry_frames[0]), self.cfg.cost)[0] if stand else 0.0)

        best = min(clips, key=lambda c: (cost(c), c.id))
        return best, best.entry_frames[0]

    def _exits(self, placed: Placed, entry: int) -> tuple[list[int], tuple[str, ...]]:
        """Feasible exit frames after ``entry`` for the tracker that executes the clip; with none, the last frame
        (as plain concatenation) and a warning."""
        c = placed.clip
        ev = self.search(c.joint_names).evidence(c)
        frames = [a for a in feasible_exits(c, ev) if a > entry + 1]
        if frames:
            return frames, ()
        checked = ev.exits_recorded or c.asset.boundary.exit.feasibility is not None
        why = " (its exit check found no survivable exit)" if checked else ""
        return [c.n - 1], (f"{c.id} has no feasible exit frame after its entry frame {entry}{why}: "
                           "left at its last frame",)

    # ------------------------------------------------------------------ transitions
    def _seam(self, placed: Placed, exit_frame: int, clip: Clip, entry: int, *, fixed: float,
              kind: str = "quintic") -> tuple[Placed, Piece, float]:
        """A seam of ``fixed`` seconds (CHOREO's duration comes from its candidate check)."""
        a = placed.world_state(exit_frame)
        T = fixed
        nxt = place_after(placed, exit_frame, clip, entry, T)
        b = nxt.world_state(entry)
        piece = seam_piece(a, b, T, clip.fps, f"seam into {clip.label}", kind)
        if piece.n:  # a seam may not go past a joint limit further than its endpoints do
            ends = np.stack([a["q"], b["q"]])[None]
            bounds = self.search(placed.clip.asset.trajectory.joint_names).bounds
            if self.method == "choreo":  # bent smoothly towards the stop
                piece.q = bend_into_limits(piece.q[None], ends, bounds, self.cfg.search.saturation_knee)[0]
            else:  # held at the stop, as a baseline's runtime would
                lo, hi = widened_limits(bounds, ends, 0.0)
                piece.q = np.clip(piece.q, lo[0], hi[0])
        return nxt, piece, T

    def _bridge(self, placed: Placed, exit_frame: int, clip: Clip, entry: int, *,
                fixed: float | tuple[float, float]) -> tuple[Placed, list, float]:
        if self.standing is None:
            raise CompositionError(f"the library has no standing asset for bridges (label "
                                   f"{self.cfg.bridge.stand_label!r}): add one with "
                                   "'skillmotion library add-standing LIB'", field="bridge")
        stand = self.standing
        n_stand = standing_frames(self.cfg, stand)
        f_in, f_out = fixed if isinstance(fixed, tuple) else (fixed, fixed)
        placed_stand, seam_in, t_in = self._seam(placed, exit_frame, stand, 0, fixed=f_in)
        stand_piece = skill_piece(placed_stand, 0, n_stand, kind="bridge")
        stand_piece.name = "standing bridge"
        nxt, seam_out, t_out = self._seam(placed_stand, n_stand - 1, clip, entry, fixed=f_out)
        seam_in.name = f"seam into standing (before {clip.label})"
        return nxt, [seam_in, stand_piece, seam_out], t_in + self.cfg.bridge.stand_s + t_out

    # ------------------------------------------------------------------ main loop
    def compose(self, labels: list[str]) -> ComposeResult:
        if not labels:
            raise CompositionError("empty plan", field="plan")
        missing = [lab for lab in labels if not self.clips.get(lab)]
        if missing:
            raise CompositionError(f"no admitted asset carries the label {missing[0]!r}", field="plan")
        names = self.clips[labels[0]][0].joint_names
        first, entry = self._first(labels[0], names)
        program = Program(fps=first.fps, joint_names=names)
        placed = place_first(first, entry)
        chosen, boundaries = [first.id], []
        for i, label in enumerate(labels[1:]):
            placed, entry, boundary = self._boundary(program, placed, entry, label, i, names)
            boundaries.append(boundary)
            chosen.append(placed.clip.id)
        program.add(skill_piece(placed, entry, placed.clip.n))
        traj, segments = program.render()
        if self.cfg.routing.trackers:
            segments = self._routed(segments, names)
        return ComposeResult(traj, segments, tuple(boundaries), tuple(chosen))

    def _routed(self, segments: tuple[CompositionSegment, ...], names: tuple[str, ...]
                ) -> tuple[CompositionSegment, ...]:
        """Each segment with its tracker: a skill its asset's routed tracker, a seam, bridge or blend the
        incoming skill's (every plan ends in a skill, so each transition has one)."""
        search = self.search(names)
        by_id = {c.id: c for cs in self.clips.values() for c in cs}
        out: list[CompositionSegment] = []
        incoming: str | None = None
        for seg in reversed(segments):
            if seg.kind == "skill" and seg.asset_id in by_id:
                incoming = search.tracker_of(by_id[seg.asset_id])
            out.append(replace(seg, tracker=incoming))
        return tuple(reversed(out))

    def _boundary(self, program: Program, placed: Placed, entry: int, label: str, index: int,
                  names: tuple[str, ...]) -> tuple[Placed, int, CompositionBoundary]:
        c = placed.clip
        m = self.method
        if m == "motion-matching":
            return self._motion_match(program, placed, entry, label, index)
        if m in ("direct", "hermite", "stand-bridge"):
            nxt_clip = self.clips[label][0]
            exit_frame, nxt_entry = c.n - 1, 0
            d, terms = mismatch(c.state(exit_frame), nxt_clip.state(nxt_entry), self.cfg.cost)
            program.add(skill_piece(placed, entry, exit_frame + 1))
            if m == "direct":
                nxt = place_after(placed, exit_frame, nxt_clip, nxt_entry, 1.0 / c.fps)
                seam_s, decision = 0.0, "direct"
            elif m == "hermite":
                nxt, piece, seam_s = self._seam(placed, exit_frame, nxt_clip, nxt_entry,
                                                fixed=self.cfg.hermite_window_s, kind="hermite")
                program.add(piece)
                decision = "hermite"
            else:
                nxt, pieces, seam_s = self._bridge(placed, exit_frame, nxt_clip, nxt_entry,
                                                   fixed=self.cfg.fixed_seam_s)
                for p in pieces:
                    program.add(p)
                decision = "bridge"
            return nxt, nxt_entry, CompositionBoundary(index=index, from_asset=c.id, to_asset=nxt_clip.id, d=d,
                                                       terms=terms, decision=decision, seam_s=seam_s,
                                                       exit_frame=exit_frame, entry_frame=nxt_entry)
        return self._choreo(program, placed, entry, label, index, names)

    def _choreo(self, program: Program, placed: Placed, entry: int, label: str, index: int,
                names: tuple[str, ...]) -> tuple[Placed, int, CompositionBoundary]:
        c = placed.clip
        exits, exit_warnings = self._exits(placed, entry)
        clips = self.clips[label] if self.cfg.compatibility else self.clips[label][:1]
        entries = [(k, b) for k in clips for b in (k.entry_frames if self.cfg.compatibility else k.entry_frames[:1])]
        search = self.search(names)
        v = self.cfg.verify
        choices = search.choose(c, exits, entries, want=max(v.candidates, 1) if self.verifier else 1)
        verification = None
        if self.verifier is not None and v.candidates > 0 and self._worth_verifying(choices, search):
            choices, verification = self._verified(placed, entry, choices)
        if self.verifier is not None and v.draws > 0 and self.cfg.conditions != "nominal" and choices[0].family:
            choices, verification = self._verified_by_draws(placed, entry, choices[0])
        return self._apply(program, placed, entry, choices[0], index, exit_warnings, verification)

    def _transition(self, placed: Placed, ch: Choice) -> tuple[Placed, list, float, int]:
        """The pieces of the choice's transition, its seconds, and the successor frame its skill piece starts at
        (after a blend, which replaces the successor's first frames)."""
        if ch.decision == "seam":
            nxt, piece, seam_s = self._seam(placed, ch.exit_frame, ch.clip, ch.entry_frame, fixed=ch.seam_s[0])
            return nxt, [piece], seam_s, ch.entry_frame
        if ch.decision == "cut":
            return place_after(placed, ch.exit_frame, ch.clip, ch.entry_frame, 1.0 / ch.clip.fps), [], 0.0, \
                ch.entry_frame
        if ch.decision == "blend":
            assert ch.half_life_s is not None
            return self._inertialization(placed, ch)
        nxt, pieces, seam_s = self._bridge(placed, ch.exit_frame, ch.clip, ch.entry_frame,
                                           fixed=(ch.seam_s[0], ch.seam_s[1]))
        return nxt, pieces, seam_s, ch.entry_frame

    def _inertialization(self, placed: Placed, ch: Choice) -> tuple[Placed, list, float, int]:
        """The successor from its entry frame at once, the offset from the exit state decaying with the chosen
        half-life (``skillmotion_composer.transitions``), bent away from joint stops as CHOREO's seams are."""
        assert ch.half_life_s is not None
        c, b, h = ch.clip, ch.entry_frame, ch.half_life_s
        nxt = place_after(placed, ch.exit_frame, c, b, 1.0 / c.fps)
        n = min(blend_frames(h, c.fps), c.n - 1 - b)
        a = placed.world_state(ch.exit_frame)
        builder = FamilyBuilder(self.search(c.joint_names).bounds, self.cfg.family, self.cfg.bounds,
                                self.cfg.search.saturation_knee, c.fps)
        piece = inertialization_piece(nxt, b, b + n, a, h, builder.blend_q((a["q"], a["qd"]), c.q[b:b + n],
                                                                           c.qd[b:b + n], h))
        return nxt, [piece], n / c.fps, b + n

    def _worth_verifying(self, choices: list[Choice], search: BoundarySearch) -> bool:
        """Verify where the best has no evidence for the tracker, or the runner-up is within the margin."""
        if search.evidence(choices[0].clip).result is None:
            return True
        return len(choices) > 1 and choices[1].score - choices[0].score < self.cfg.verify.margin

    def _verified(self, placed: Placed, entry: int, choices: list[Choice]) -> tuple[list[Choice], dict]:
        """Execute each candidate briefly (predecessor's end, transition, successor's start); the first
        that survives goes first. None surviving: the ranking stands, with a warning."""
        assert self.verifier is not None
        c = placed.clip
        survived, wall = [], 0.0
        for ch in choices:
            tracker = self.search(c.asset.trajectory.joint_names).tracker_of(ch.clip)  # routed: the successor's
            res = self.verifier(self._mini(placed, entry, ch), tracker=tracker, name=f"verify {c.id} -> {ch.clip.id}")
            wall += res.wall_s
            survived.append(bool(res.survived))
            if res.survived:
                break
        k = survived.index(True) if True in survived else -1
        record = {"tried": len(survived), "survived": int(sum(survived)), "chosen": k, "wall_s": round(wall, 4)}
        if k < 0:
            warn = f"none of the {len(survived)} candidates verified by simulation survived; the ranking stands"
            return [replace(choices[0], warnings=choices[0].warnings + (warn,))], record
        return [choices[k]], record

    def _mini(self, placed: Placed, entry: int, ch: Choice) -> Trajectory:
        """The short reference a verifier executes: the predecessor's last ``lead_s``, the transition and the
        successor's first ``follow_s``."""
        v, c = self.cfg.verify, placed.clip
        nxt, pieces, _, start = self._transition(placed, ch)
        mini = Program(fps=c.fps, joint_names=c.asset.trajectory.joint_names)
        mini.add(skill_piece(placed, max(entry, ch.exit_frame - int(round(v.lead_s * c.fps))), ch.exit_frame + 1))
        for p in pieces:
            mini.add(p)
        mini.add(skill_piece(nxt, start, min(ch.clip.n, ch.entry_frame + int(round(v.follow_s * c.fps)))))
        return mini.render()[0]

    def _verified_by_draws(self, placed: Placed, entry: int, ch: Choice) -> tuple[list[Choice], dict]:
        """The least risky transitions of the chosen pair executed under ``verify.draws`` draws of the declared
        conditions, in one batch; the one surviving most draws is kept (ties: the least risky by the prior),
        its risk the share of draws it fell in."""
        v = self.cfg.verify
        verifier = self.verifier
        if not isinstance(verifier, DrawVerifier):
            raise CompositionError("the transition verifier cannot run perturbation draws", field="verify")
        options = [replace(ch, family=()), *ch.family]
        tracker = self.search(placed.clip.joint_names).tracker_of(ch.clip)
        survived, wall = verifier.draws([self._mini(placed, entry, o) for o in options], tracker=tracker,
                                        conditions=self.cfg.conditions, k=v.draws)
        k = max(range(len(options)), key=lambda i: (survived[i], -i))
        best = replace(options[k], risk=1.0 - survived[k] / v.draws,
                       risk_source=f"verified:{v.draws} draws({self.cfg.conditions}):{tracker}")
        record = {"tried": len(options), "survived": sum(1 for s in survived if s == v.draws), "chosen": k,
                  "wall_s": round(wall, 4)}
        return [best], record

    def _apply(self, program: Program, placed: Placed, entry: int, ch: Choice, index: int,
               warnings: tuple[str, ...], verification: dict | None = None) -> tuple[Placed, int, CompositionBoundary]:
        nxt, pieces, seam_s, start = self._transition(placed, ch)
        program.add(skill_piece(placed, entry, ch.exit_frame + 1))
        for p in pieces:
            program.add(p)
        return nxt, start, CompositionBoundary(
            index=index, from_asset=placed.clip.id, to_asset=ch.clip.id, d=ch.d, terms=ch.terms,
            decision=ch.decision, seam_s=seam_s, exit_frame=ch.exit_frame, entry_frame=ch.entry_frame,
            rejected=ch.rejected, score=ch.score, evidence=ch.evidence,
            tracker=self.search(placed.clip.asset.trajectory.joint_names).tracker_of(ch.clip),
            warnings=warnings + ch.warnings, verification=verification, half_life_s=ch.half_life_s,
            risk=ch.risk, risk_source=ch.risk_source)

    # ------------------------------------------------------------------ motion matching
    def _motion_match(self, program: Program, placed: Placed, entry: int, label: str,
                      index: int) -> tuple[Placed, int, CompositionBoundary]:
        c = placed.clip
        cost = self.cfg.cost
        exit_frame = c.n - 1
        a = placed.world_state(exit_frame)
        v_local = c.velocity_local(exit_frame)
        # query: the current pose and velocity, and the root path they would continue (constant velocity)
        query = np.concatenate([c.q[exit_frame] / cost.sigma_q, c.qd[exit_frame] / cost.sigma_qd,
                                np.concatenate([v_local[:2] * t for t in MM_FUTURE_S]) / cost.sigma_v])
        best: tuple[float, Clip, int] | None = None
        for clip in self.clips[label]:
            last = max(int(clip.n * MM_MAX_START), 1)
            feats = np.concatenate([clip.q[:last] / cost.sigma_q, clip.qd[:last] / cost.sigma_qd,
                                    clip.future_features(MM_FUTURE_S)[:last] / cost.sigma_v], axis=1)
            dist = np.sum((feats - query) ** 2, axis=1)
            frame = int(np.argmin(dist))
            if best is None or dist[frame] < best[0]:
                best = (float(dist[frame]), clip, frame)
        assert best is not None
        _, nxt_clip, nxt_entry = best
        d, terms = mismatch(c.state(exit_frame), nxt_clip.state(nxt_entry), self.cfg.cost)
        program.add(skill_piece(placed, entry, exit_frame + 1))
        nxt = place_after(placed, exit_frame, nxt_clip, nxt_entry, 1.0 / c.fps)
        # the blend replaces the successor's first frames; the caller appends the rest from its entry
        blend = blend_piece(nxt, nxt_entry, min(nxt_entry + int(round(self.cfg.blend_s * c.fps)), nxt_clip.n), a,
                            self.cfg.blend_s)
        # an offset decaying over the blend can carry a joint past its limit: hold it at the limit, as a
        # motion-matching runtime would
        blend.q = np.clip(blend.q, self.profile.lower, self.profile.upper)
        program.add(blend)
        new_entry = nxt_entry + blend.n
        if new_entry >= nxt_clip.n:
            new_entry = nxt_clip.n - 1
        return nxt, new_entry, CompositionBoundary(index=index, from_asset=c.id, to_asset=nxt_clip.id, d=d, terms=terms,
                                                   decision="blend", seam_s=self.cfg.blend_s, exit_frame=exit_frame,
                                                   entry_frame=nxt_entry)
