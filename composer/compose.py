"""Compose a plan into one executable reference: CHOREO and its four baselines, one interface.

For each boundary the method chooses the splice pair (exit frame of the predecessor,
asset and entry frame of the successor) and the transition:

* ``choreo``: state-conditioned entry matching over every asset with the label and
  every feasible exit x entry candidate, ranked by the boundary mismatch d; d < delta:
  a quintic seam whose length grows with the gap, else a standing bridge (quintic into
  standing, stand, quintic out); constructed transitions are validated and the next
  candidate tried when one breaks a bound.
* ``direct``: plain concatenation (last frame, then first frame).
* ``hermite``: a cubic Hermite seam over a fixed window at every boundary.
* ``stand-bridge``: a standing bridge with fixed 0.5 s quintics at every boundary.
* ``motion-matching``: a feature search over the frames of the label's assets (pose,
  velocity, future root path) for the best entry, then a short inertialization blend.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from composer.clip import Clip
from composer.config import DEFAULT_CONFIG, ComposerConfig
from composer.cost import mismatch, mismatch_matrix
from composer.errors import CompositionError
from composer.program import Placed, Program, blend_piece, place_after, place_first, seam_piece, skill_piece
from composer.seams import seam_duration
from composer.validation import check_frames
from skillmotion_io.model.composition import CompositionBoundary, CompositionSegment
from skillmotion_io.profiles import get_profile

METHODS = ("choreo", "direct", "hermite", "stand-bridge", "motion-matching")
MAX_TRIES = 8  # candidate pairs tried before a boundary gives up on seams
MM_FUTURE_S = (0.33, 0.67, 1.0)  # motion matching's future root samples
MM_MAX_START = 0.5  # motion matching may enter at most this far (fraction) into a clip


@dataclass(frozen=True)
class ComposeResult:
    trajectory: object
    segments: tuple[CompositionSegment, ...]
    boundaries: tuple[CompositionBoundary, ...]
    chosen: tuple[str, ...]  # asset ids, one per plan step


class Composer:
    def __init__(self, clips: dict[str, list[Clip]], *, standing: Clip | None, profile: str,
                 config: ComposerConfig = DEFAULT_CONFIG, method: str = "choreo") -> None:
        if method not in METHODS:
            raise CompositionError(f"unknown method {method!r}; known: {', '.join(METHODS)}", field="method")
        self.clips = {label: sorted(cs, key=lambda c: c.id) for label, cs in clips.items()}
        self.standing = standing
        self.profile = get_profile(profile)
        self.cfg = config
        self.method = method

    # ------------------------------------------------------------------ selection
    def _first(self, label: str) -> tuple[Clip, int]:
        clips = self.clips[label]
        if not (self.cfg.compatibility and self.method == "choreo") or self.standing is None:
            return clips[0], clips[0].entry_frames[0]
        stand = self.standing.state(0)
        best = min(((mismatch(stand, c.state(b), self.cfg.cost)[0], c.id, b, c) for c in clips
                    for b in c.entry_frames), key=lambda x: (x[0], x[1], x[2]))
        return best[3], best[2]

    def _exits(self, placed: Placed, entry: int) -> list[int]:
        c = placed.clip
        frames = [a for a in c.exit_frames if a > entry + 1]
        if not frames:
            raise CompositionError(
                f"{c.id} cannot be left: no feasible exit frame after its entry frame {entry}"
                + (" (its exit check found no survivable exit)" if c.asset.boundary.exit.feasibility else ""),
                field="boundary.exit")
        return frames

    def _pairs(self, placed: Placed, entry: int, label: str) -> list[tuple[float, dict, int, Clip, int]]:
        """Candidate (d, terms, exit, clip, entry) pairs, best first."""
        exits = self._exits(placed, entry)
        clips = self.clips[label] if self.cfg.compatibility else self.clips[label][:1]
        entries = [(c, b) for c in clips for b in (c.entry_frames if self.cfg.compatibility else c.entry_frames[:1])]
        ex_states = [placed.clip.state(a) for a in exits]
        d = mismatch_matrix(ex_states, [c.state(b) for c, b in entries], self.cfg.cost)
        if self.cfg.continuity:
            order = np.argsort(d, axis=None, kind="stable")
        else:  # ranking without the weighted costs: latest exit, default entry, in order
            order = np.array([i * len(entries) + j for i in reversed(range(len(exits))) for j in range(len(entries))])
        out = []
        for flat in order[:MAX_TRIES * 4]:
            i, j = divmod(int(flat), len(entries))
            c, b = entries[j]
            val, terms = mismatch(ex_states[i], c.state(b), self.cfg.cost)
            out.append((val, terms, exits[i], c, b))
        return out

    # ------------------------------------------------------------------ transitions
    def _seam_length(self, a: dict, b: dict) -> float:
        s = self.cfg.seam
        return seam_duration(float(np.abs(a["q"] - b["q"]).max()), float(a["pos"][2] - b["pos"][2]), 0.0,
                             min_s=s.min_s, max_s=s.max_s, joint_speed=s.joint_speed, height_speed=s.height_speed,
                             planar_speed=s.planar_speed)

    def _validate(self, before: np.ndarray, seam_q: np.ndarray, after: np.ndarray, fps: float,
                  names: tuple[str, ...]) -> list[str]:
        if not self.cfg.bridge_validation:
            return []
        return check_frames(np.concatenate([before[None], seam_q, after[None]]), fps, self.profile, names,
                            self.cfg.bounds)

    def _seam(self, placed: Placed, exit_frame: int, clip: Clip, entry: int, *, fixed: float | None,
              kind: str = "quintic") -> tuple[Placed, object, float]:
        a = placed.world_state(exit_frame)
        T = fixed if fixed is not None else self._seam_length(a, {"q": clip.q[entry], "pos": clip.pos[entry]})
        nxt = place_after(placed, exit_frame, clip, entry, T)
        b = nxt.world_state(entry)
        piece = seam_piece(a, b, T, clip.fps, f"seam into {clip.label}", kind)
        return nxt, piece, T

    def _bridge(self, placed: Placed, exit_frame: int, clip: Clip, entry: int, *,
                fixed: float | None) -> tuple[Placed, list, float]:
        if self.standing is None:
            raise CompositionError("the library has no standing asset for bridges (label 'stand'): add one with "
                                   "'skillmotion library add-standing LIB'", field="bridge")
        stand = self.standing
        n_stand = min(max(int(round(self.cfg.bridge.stand_s * stand.fps)), 1), stand.n)
        placed_stand, seam_in, t_in = self._seam(placed, exit_frame, stand, 0, fixed=fixed)
        stand_piece = skill_piece(placed_stand, 0, n_stand, kind="bridge")
        stand_piece.name = "standing bridge"
        nxt, seam_out, t_out = self._seam(placed_stand, n_stand - 1, clip, entry, fixed=fixed)
        seam_in.name = f"seam into standing (before {clip.label})"
        return nxt, [seam_in, stand_piece, seam_out], t_in + self.cfg.bridge.stand_s + t_out

    # ------------------------------------------------------------------ main loop
    def compose(self, labels: list[str]) -> ComposeResult:
        if not labels:
            raise CompositionError("empty plan", field="plan")
        missing = [lab for lab in labels if not self.clips.get(lab)]
        if missing:
            raise CompositionError(f"no admitted asset carries the label {missing[0]!r}", field="plan")
        first, entry = self._first(labels[0])
        names = first.asset.trajectory.joint_names
        program = Program(fps=first.fps, joint_names=names)
        placed = place_first(first, entry)
        chosen, boundaries = [first.id], []
        for i, label in enumerate(labels[1:]):
            placed, entry, boundary = self._boundary(program, placed, entry, label, i, names)
            boundaries.append(boundary)
            chosen.append(placed.clip.id)
        program.add(skill_piece(placed, entry, placed.clip.n))
        traj, segments = program.render()
        return ComposeResult(traj, segments, tuple(boundaries), tuple(chosen))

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
        rejected: list[str] = []
        pairs = self._pairs(placed, entry, label)
        for d, terms, exit_frame, nxt_clip, nxt_entry in pairs[:MAX_TRIES]:
            if d >= self.cfg.delta:
                break  # pairs are ranked: from here on only bridges
            nxt, piece, seam_s = self._seam(placed, exit_frame, nxt_clip, nxt_entry, fixed=None)
            problems = self._validate(c.q[exit_frame], piece.q, nxt_clip.q[nxt_entry], c.fps, names)
            if problems:
                rejected.append(f"seam {c.id}@{exit_frame} -> {nxt_clip.id}@{nxt_entry}: {problems[0]}")
                continue
            program.add(skill_piece(placed, entry, exit_frame + 1))
            program.add(piece)
            return nxt, nxt_entry, CompositionBoundary(index=index, from_asset=c.id, to_asset=nxt_clip.id, d=d,
                                                       terms=terms, decision="seam", seam_s=seam_s,
                                                       exit_frame=exit_frame, entry_frame=nxt_entry,
                                                       rejected=tuple(rejected))
        for d, terms, exit_frame, nxt_clip, nxt_entry in pairs[:MAX_TRIES]:
            nxt, pieces, seam_s = self._bridge(placed, exit_frame, nxt_clip, nxt_entry, fixed=None)
            stand = pieces[1]
            problems = (self._validate(c.q[exit_frame], pieces[0].q, stand.q[0], c.fps, names)
                        + self._validate(stand.q[-1], pieces[2].q, nxt_clip.q[nxt_entry], c.fps, names))
            if problems:
                rejected.append(f"bridge {c.id}@{exit_frame} -> {nxt_clip.id}@{nxt_entry}: {problems[0]}")
                continue
            program.add(skill_piece(placed, entry, exit_frame + 1))
            for p in pieces:
                program.add(p)
            return nxt, nxt_entry, CompositionBoundary(index=index, from_asset=c.id, to_asset=nxt_clip.id, d=d,
                                                       terms=terms, decision="bridge", seam_s=seam_s,
                                                       exit_frame=exit_frame, entry_frame=nxt_entry,
                                                       rejected=tuple(rejected))
        raise CompositionError(f"no valid transition from {c.id} to {label!r}: " + "; ".join(rejected[:3]),
                               field="plan")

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
