"""The composed reference under construction: skill pieces, seams and bridges in world frames.

Each skill is placed by a planar transform (alignment); seams are generated between
the world-frame state of the last kept frame of one piece and the first kept frame
of the next. Rendering concatenates the pieces into one 30 Hz trajectory and a
segment table.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skillmotion_composer.align import alignment_for, planar_transform
from skillmotion_composer.clip import Clip
from skillmotion_composer.seams import hermite_seam, quintic_coefficients, quintic_seam, spring_offset
from skillmotion_io import rotations
from skillmotion_io.model import Trajectory
from skillmotion_io.model.composition import CompositionSegment
from skillmotion_io.motion.build import make_trajectory


@dataclass(frozen=True, eq=False)
class Placed:
    """A clip in the world: the planar transform that places it."""

    clip: Clip
    dyaw: float
    pivot: np.ndarray
    target: np.ndarray

    def root(self, frames: np.ndarray | slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.clip
        return planar_transform(c.pos[frames], c.quat[frames], c.vel[frames], pivot=self.pivot, dyaw=self.dyaw,
                                target=self.target)

    def world_state(self, frame: int) -> dict[str, np.ndarray]:
        pos, quat, vel = self.root(slice(frame, frame + 1))
        c = self.clip
        _, _, acc = planar_transform(c.pos[frame:frame + 1], c.quat[frame:frame + 1], c.acc[frame:frame + 1],
                                     pivot=self.pivot, dyaw=self.dyaw, target=self.target)
        return {"q": c.q[frame], "qd": c.qd[frame], "qdd": c.qdd[frame], "pos": pos[0], "quat": quat[0],
                "vel": vel[0], "acc": acc[0], "yaw": c.yaw[frame] + self.dyaw, "yaw_rate": c.yaw_rate[frame]}


def place_first(clip: Clip, entry: int) -> Placed:
    """The first skill: its entry frame at the origin facing +x."""
    return Placed(clip, -float(clip.yaw[entry]), clip.pos[entry].copy(), np.zeros(3))


def place_after(prev: Placed, exit_frame: int, clip: Clip, entry: int, lead_s: float) -> Placed:
    """``clip`` aligned so that its entry continues ``prev`` leaving at ``exit_frame`` after ``lead_s``."""
    s = prev.world_state(exit_frame)
    dyaw, target = alignment_for(s["pos"], s["quat"], s["vel"], float(s["yaw_rate"]), clip.pos[entry],
                                 clip.quat[entry], clip.velocity_local(entry), float(clip.yaw_rate[entry]), lead_s)
    return Placed(clip, dyaw, clip.pos[entry].copy(), target)


@dataclass
class Piece:
    kind: str  # skill | seam | bridge | blend
    name: str
    q: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    contacts: np.ndarray
    confidence: np.ndarray
    asset_id: str | None = None
    source_frames: tuple[int, int] | None = None

    @property
    def n(self) -> int:
        return int(self.q.shape[0])


def skill_piece(placed: Placed, start: int, stop: int, kind: str = "skill") -> Piece:
    """Frames [start, stop) of a placed clip."""
    c = placed.clip
    pos, quat, _ = placed.root(slice(start, stop))
    return Piece(kind=kind, name=c.label if kind == "skill" else c.id, q=c.q[start:stop], pos=pos, quat=quat,
                 contacts=c.contacts[start:stop], confidence=c.confidence[start:stop], asset_id=c.id,
                 source_frames=(start, stop))


def _tilt(quat: np.ndarray, yaw: float) -> np.ndarray:
    return rotations.quat_mul(rotations.yaw_quat(-yaw), quat)


def seam_piece(a: dict[str, np.ndarray], b: dict[str, np.ndarray], T: float, fps: float, name: str,
               kind: str = "quintic") -> Piece:
    """Interior frames from world state ``a`` to world state ``b`` over T seconds.

    Joints and root position follow the seam operator (quintic: C2; hermite: C1); the
    heading follows the same operator on the unwrapped yaw angle and the remaining tilt
    is slerped along the quintic's smooth blend, so the root moves consistently.
    """
    yaw_b = a["yaw"] + float(np.angle(np.exp(1j * (b["yaw"] - a["yaw"]))))  # the short way round
    if kind == "quintic":
        q = quintic_seam(a["q"], a["qd"], a["qdd"], b["q"], b["qd"], b["qdd"], T, fps)
        pos = quintic_seam(a["pos"], a["vel"], a["acc"], b["pos"], b["vel"], b["acc"], T, fps)
        yaw = quintic_seam([a["yaw"]], [a["yaw_rate"]], [0.0], [yaw_b], [b["yaw_rate"]], [0.0], T, fps)[:, 0]
    else:
        q = hermite_seam(a["q"], a["qd"], b["q"], b["qd"], T, fps)
        pos = hermite_seam(a["pos"], a["vel"], b["pos"], b["vel"], T, fps)
        yaw = hermite_seam(np.array([a["yaw"]]), np.array([a["yaw_rate"]]), np.array([yaw_b]),
                           np.array([b["yaw_rate"]]), T, fps)[:, 0]
    n = q.shape[0] + 1
    s = np.arange(1, n) / n
    blend = s**3 * (10 - 15 * s + 6 * s**2)
    tilt = rotations.slerp(np.broadcast_to(_tilt(a["quat"], float(a["yaw"])), (len(s), 4)),
                           np.broadcast_to(_tilt(b["quat"], float(yaw_b)), (len(s), 4)), blend)
    quat = rotations.quat_mul(rotations.yaw_quat(yaw), tilt)
    unknown = np.zeros((len(s), 2))
    return Piece(kind="seam", name=name, q=q, pos=pos, quat=quat, contacts=unknown, confidence=unknown.copy())


def blend_piece(placed: Placed, start: int, stop: int, a: dict[str, np.ndarray], blend_s: float) -> Piece:
    """Motion matching's inertialization: the successor from ``start`` with the offset to the
    predecessor's last state decaying smoothly to zero over ``blend_s``."""
    piece = skill_piece(placed, start, stop)
    c = placed.clip
    n_blend = min(max(int(round(blend_s * c.fps)), 1), piece.n)
    s = np.arange(piece.n) / n_blend
    decay = np.where(s < 1, 1 - s**3 * (10 - 15 * s + 6 * s**2), 0.0)[:, None]
    piece.q = piece.q + decay * (a["q"] - piece.q[0])
    dz = a["pos"][2] - piece.pos[0, 2]
    piece.pos = piece.pos.copy()
    piece.pos[:, 2] += decay[:, 0] * dz
    piece.kind, piece.name = "blend", f"blend into {c.label}"
    return piece


def inertialization_piece(placed: Placed, start: int, stop: int, a: dict[str, np.ndarray], half_life_s: float,
                          q: np.ndarray) -> Piece:
    """CHOREO's inertialization blend: the successor's frames [start, stop) with joints ``q`` (the successor's
    plus the decaying offset, ``skillmotion_composer.transitions.FamilyBuilder.blend_q``) and the root height's offset
    from the exit state ``a`` decaying by the same spring (position and vertical velocity continuous)."""
    piece = skill_piece(placed, start, stop)
    c = placed.clip
    t = np.arange(1, piece.n + 1) / c.fps
    z, vz = piece.pos[0, 2], c.vel[start, 2]
    dz = spring_offset(np.array([a["pos"][2] - (z - vz / c.fps)]), np.array([a["vel"][2] - vz]), half_life_s, t)
    piece.q = q
    piece.pos = piece.pos.copy()
    piece.pos[:, 2] += dz[:, 0]
    piece.kind, piece.name = "blend", f"blend into {c.label}"
    return piece


@dataclass
class Program:
    fps: float
    joint_names: tuple[str, ...]
    pieces: list[Piece] = field(default_factory=list)

    def add(self, piece: Piece) -> None:
        if piece.n:
            self.pieces.append(piece)

    @property
    def num_frames(self) -> int:
        return sum(p.n for p in self.pieces)

    def render(self) -> tuple[Trajectory, tuple[CompositionSegment, ...]]:
        q = np.concatenate([p.q for p in self.pieces])
        pos = np.concatenate([p.pos for p in self.pieces])
        quat = np.concatenate([p.quat for p in self.pieces])
        contacts = np.concatenate([p.contacts for p in self.pieces])
        confidence = np.concatenate([p.confidence for p in self.pieces])
        traj = make_trajectory(fps=self.fps, joint_names=self.joint_names, joint_pos=q, root_pos=pos,
                               root_quat_wxyz=quat, contacts=contacts, contact_confidence=confidence)
        segments, start = [], 0
        for p in self.pieces:
            segments.append(CompositionSegment(name=p.name, kind=p.kind, start_frame=start, end_frame=start + p.n,
                                               asset_id=p.asset_id, source_frames=p.source_frames))
            start += p.n
        return traj, tuple(segments)


__all__ = ["Piece", "Placed", "Program", "blend_piece", "inertialization_piece", "place_after", "place_first", "quintic_coefficients",
           "seam_piece", "skill_piece"]
