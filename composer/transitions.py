"""The transition family of one boundary: every way of joining a chosen exit to a chosen entry.

Once CHOREO has picked the splice pair (exit frame, successor asset, entry frame), the
transition between them can be any of:

* ``cut``: the successor's entry frame follows the exit frame directly (plain concatenation,
  at CHOREO's pair rather than last frame to first);
* ``blend``: inertialization: the successor starts at once and the offset from the
  predecessor's exit state (position and velocity) decays as a critically damped spring
  with a chosen half-life (the technique of Gears of War's inertialization and of dead
  blending), so the reference is the successor's own motion almost everywhere;
* ``seam``: a quintic (C2) seam, over durations from the shortest the joint velocity and
  acceleration limits allow up to the CHOREO paper's rule and its stretched checks;
* ``bridge``: the standing bridge (a quintic into standing, standing, a quintic out).

Each option is built (where it has frames), bent away from joint stops and checked like
any CHOREO transition (``skillmotion_composer.validation``), and described by what a risk model needs:
its seconds of synthetic reference, its mismatch and the peak joint speed it asks of the
tracker as a fraction of the limit (``skillmotion_composer.transition_risk`` estimates the risk).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillmotion_composer.config import FamilyConfig, ValidationBounds
from skillmotion_composer.seams import LN2, quintic_seams, spring_offset
from skillmotion_composer.validation import JointBounds, bend_into_limits, check_batch

QUINTIC_PEAK_SPEED = 1.875  # peak speed of a rest-to-rest quintic over gap/T
QUINTIC_PEAK_ACC = 5.7735  # peak acceleration of a rest-to-rest quintic over gap/T^2


@dataclass(frozen=True)
class TransitionOption:
    """One member of a boundary's transition family, with what the risk model reads."""

    kind: str  # cut | blend | seam | bridge
    seam_s: tuple[float, ...]  # seam: (T,); bridge: (T_in, T_out); blend, cut: ()
    half_life_s: float | None  # blend only
    exposure_s: float  # seconds of reference that no clip recorded, weighted by how far it departs (blend: 1.44 h)
    gap_d: float  # the mismatch the option bridges (a bridge: exit to standing plus standing to entry)
    peak_speed: float  # largest reference joint speed the option asks for, as a fraction of that joint's limit
    excess: float = 0.0  # validation's violation score (0: passes)
    problems: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def label(self) -> str:
        if self.kind == "blend":
            return f"blend h={self.half_life_s:g}s"
        if self.kind == "cut":
            return "cut"
        return f"{self.kind} " + "+".join(f"{t:.2f}" for t in self.seam_s) + "s"


def shortest_seam_s(qa: np.ndarray, qb: np.ndarray, bounds: JointBounds, limits: ValidationBounds,
                    fps: float) -> float:
    """The shortest rest-to-rest quintic from ``qa`` to ``qb`` whose peak joint speed and acceleration stay
    within each joint's velocity limit and the acceleration bound (at least two frame intervals)."""
    gap = np.abs(qb - qa)
    speed = QUINTIC_PEAK_SPEED * gap / np.where(np.isfinite(bounds.velocity), bounds.velocity, np.inf)
    acc = np.sqrt(QUINTIC_PEAK_ACC * gap / limits.joint_acc)
    return float(max(speed.max(initial=0.0), acc.max(initial=0.0), 2.0 / fps))


def seam_grid(shortest_s: float, longest_s: float, factors: tuple[float, ...], fps: float) -> list[int]:
    """Seam lengths in frame intervals: the shortest times each factor, up to ``longest_s``, distinct."""
    frames = {max(int(np.ceil(shortest_s * f * fps - 1e-9)), 2) for f in factors if shortest_s * f <= longest_s + 1e-9}
    return sorted(frames)


def blend_frames(half_life_s: float, fps: float) -> int:
    """Frames a blend lasts: six half-lives (the offset is then under 0.3 % of where it started)."""
    return max(int(np.ceil(6.0 * half_life_s * fps)), 2)


def peak_speed_fraction(q: np.ndarray, fps: float, bounds: JointBounds) -> float:
    """Largest per-frame joint speed of frames ``q`` (F, J), as a fraction of the joint's velocity limit."""
    if q.shape[0] < 2:
        return 0.0
    speed = np.abs(np.diff(q, axis=0)).max(axis=0) * fps
    return float(np.max(speed / np.where(np.isfinite(bounds.velocity), bounds.velocity, np.inf)))


class FamilyBuilder:
    """Builds and checks a boundary's cut, blends and seams (the bridge comes from ``skillmotion_composer.choreo``)."""

    def __init__(self, bounds: JointBounds, family: FamilyConfig, limits: ValidationBounds, knee: float,
                 fps: float) -> None:
        self.bounds, self.family, self.limits, self.knee, self.fps = bounds, family, limits, knee, fps

    def cut(self, a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...], d: float) -> TransitionOption:
        """The successor's entry frame one frame after the exit: nothing built, nothing to check."""
        frames = np.stack([a[0], b[0]])
        return TransitionOption("cut", (), None, 0.0, d, peak_speed_fraction(frames, self.fps, self.bounds))

    def seams(self, a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...], d: float, longest_s: float,
              extra_frames: tuple[int, ...] = ()) -> list[TransitionOption]:
        """Quintic seams from the shortest the limits allow up to ``longest_s`` (and ``extra_frames``)."""
        shortest = shortest_seam_s(a[0], b[0], self.bounds, self.limits, self.fps)
        grid = sorted(set(seam_grid(shortest, longest_s, self.family.seam_factors, self.fps)) | set(extra_frames))
        out = []
        for n in grid:
            inner = quintic_seams(a[0][None], a[1][None], a[2][None], b[0][None], b[1][None], b[2][None], n, self.fps)
            ends = np.stack([a[0], b[0]])[None]
            inner = bend_into_limits(inner, ends, self.bounds, self.knee)
            q = np.concatenate([a[0][None, None], inner, b[0][None, None]], axis=1)
            out.append(self._checked("seam", (n / self.fps,), None, n / self.fps, d, q,
                                     np.stack([a[1], b[1]])[None], np.stack([a[2], b[2]])[None]))
        return out

    def blend_q(self, a: tuple[np.ndarray, ...], succ_q: np.ndarray, succ_qd: np.ndarray, half_life_s: float
                ) -> np.ndarray:
        """The blend's frames: the successor's ``succ_q`` (from its entry frame) plus the decaying offset from
        the exit state, the first one a frame after the exit; bent away from the joint stops."""
        t = np.arange(1, succ_q.shape[0] + 1) / self.fps
        x0 = a[0] - (succ_q[0] - succ_qd[0] / self.fps)  # from where the successor would be a frame before its entry
        q = succ_q + spring_offset(x0, a[1] - succ_qd[0], half_life_s, t)
        ends = np.stack([a[0], succ_q[-1]])[None]
        return bend_into_limits(q[None], ends, self.bounds, self.knee)[0]

    def blends(self, a: tuple[np.ndarray, ...], succ: tuple[np.ndarray, np.ndarray, np.ndarray], d: float
               ) -> list[TransitionOption]:
        """An inertialization blend per configured half-life, over the successor's frames ``succ``
        (q, qd, qdd from the entry frame on); half-lives too long for the rest of the clip are left out."""
        q_s, qd_s, qdd_s = succ
        out = []
        for h in self.family.half_lives_s:
            n = blend_frames(h, self.fps)
            if n + 1 > q_s.shape[0]:
                continue
            q = np.concatenate([a[0][None], self.blend_q(a, q_s[:n], qd_s[:n], h), q_s[n][None]])
            out.append(self._checked("blend", (), h, h / LN2, d, q[None],
                                     np.stack([a[1], qd_s[n]])[None], np.stack([a[2], qdd_s[n]])[None]))
        return out

    def _checked(self, kind: str, seam_s: tuple[float, ...], half_life: float | None, exposure: float, d: float,
                 q: np.ndarray, qd_ends: np.ndarray, qdd_ends: np.ndarray) -> TransitionOption:
        res = check_batch(q, qd_ends, qdd_ends, self.fps, self.bounds, self.limits)[0]
        return TransitionOption(kind, seam_s, half_life, exposure, d, peak_speed_fraction(q[0], self.fps, self.bounds),
                                res.excess, res.problems)
