"""Replanning from a measured state: the rest of a plan composed from where the robot is now.

After a recovery the robot stands somewhere the composed reference never was. The rest of
the plan (the interrupted skill first, retried, then the skills after it) is composed as a
new reference that starts at the measured pose: the measured state becomes a one-frame
start piece, and the boundary out of it is an ordinary boundary of the method (for CHOREO:
state-conditioned entry over every supported entry frame of the next skill's assets, ranked
by the mismatch d and the execution evidence, a quintic seam or a standing bridge, checked
by the same validation), left at that frame. Everything after is composed as usual.

The start piece's velocities are the measured ones: it is given as two frames, the second
extrapolated from the first by the measured velocities, so that the finite differences every
clip is read with return them; only its first frame enters the reference.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from skillmotion_composer.api import Composed, composed_asset, default_id
from skillmotion_composer.clip import Clip
from skillmotion_composer.compose import Composer, ComposeResult
from skillmotion_composer.config import DEFAULT_CONFIG, ComposerConfig
from skillmotion_composer.errors import CompositionError
from skillmotion_composer.library_source import SkillSource
from skillmotion_composer.program import Placed, Program, skill_piece
from skillmotion_io import rotations
from skillmotion_io.model import Provenance
from skillmotion_io.model.execution import utc_now
from skillmotion_io.motion.build import make_asset, make_trajectory
from skillmotion_io.version import LIBRARY_VERSION

START_ID = "replan/measured-state"
START_LABEL = "measured state"
START_SEGMENT = "from the measured state"


@dataclass(frozen=True, eq=False)
class StartState:
    """The robot's measured state (world frame; root angular velocity in the world frame too)."""

    joint_names: tuple[str, ...]
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    root_pos: np.ndarray
    root_quat: np.ndarray  # w,x,y,z
    root_lin_vel: np.ndarray
    root_ang_vel: np.ndarray

    def check(self) -> None:
        n = len(self.joint_names)
        for name, shape in (("joint_pos", (n,)), ("joint_vel", (n,)), ("root_pos", (3,)), ("root_quat", (4,)),
                            ("root_lin_vel", (3,)), ("root_ang_vel", (3,))):
            value = np.asarray(getattr(self, name))
            if value.shape != shape or not np.isfinite(value).all():
                raise CompositionError(f"measured state: {name} must be {shape[0]} finite numbers, got shape "
                                       f"{value.shape}", field=name)


def start_clip(state: StartState, fps: float, embodiment: str) -> Clip:
    """The measured state as a clip: frame 0 the pose, frame 1 one frame later at the measured velocities."""
    state.check()
    dt = 1.0 / fps
    w = np.asarray(state.root_ang_vel, dtype=np.float64)
    angle = float(np.linalg.norm(w)) * dt
    axis = w / np.linalg.norm(w) if angle > 0 else np.zeros(3)
    turn = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
    q0 = np.asarray(state.root_quat, dtype=np.float64)
    traj = make_trajectory(
        fps=fps, joint_names=state.joint_names,
        joint_pos=np.stack([state.joint_pos, state.joint_pos + dt * np.asarray(state.joint_vel)]),
        root_pos=np.stack([state.root_pos, state.root_pos + dt * np.asarray(state.root_lin_vel)]),
        root_quat_wxyz=np.stack([q0, rotations.quat_mul(turn, q0)]))
    prov = Provenance(source_kind="composed", converter="skillmotion.composer/replan",
                      converter_version=LIBRARY_VERSION, created=utc_now())
    return Clip(make_asset(asset_id=START_ID, trajectory=traj, label=START_LABEL, provenance=prov,
                           embodiment=embodiment))


class StateComposer(Composer):
    """A composer whose first piece is a given start clip, left at its first frame."""

    def __init__(self, start: Clip, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.start = start

    def _exits(self, placed: Placed, entry: int) -> tuple[list[int], tuple[str, ...]]:
        if placed.clip is self.start:
            return [0], ()  # leave now
        return super()._exits(placed, entry)

    def compose_from_start(self, labels: list[str]) -> ComposeResult:
        missing = [lab for lab in labels if not self.clips.get(lab)]
        if missing:
            raise CompositionError(f"no admitted asset carries the label {missing[0]!r}", field="plan")
        names = self.start.asset.trajectory.joint_names
        program = Program(fps=self.start.fps, joint_names=names)
        placed = Placed(self.start, 0.0, self.start.pos[0].copy(), self.start.pos[0].copy())  # where it is
        entry, chosen, boundaries = 0, [], []
        for i, label in enumerate(labels):
            placed, entry, boundary = self._boundary(program, placed, entry, label, i, names)
            boundaries.append(boundary)
            chosen.append(placed.clip.id)
        program.add(skill_piece(placed, entry, placed.clip.n))
        first = program.pieces[0]
        first.kind, first.name, first.asset_id, first.source_frames = "seam", START_SEGMENT, None, None
        traj, segments = program.render()
        return ComposeResult(traj, segments, tuple(boundaries), tuple(chosen))


def without(clips: list[Clip], avoid: Sequence[str]) -> list[Clip]:
    """``clips`` less those whose asset id is in ``avoid``, unless that leaves none."""
    avoided = set(avoid)
    kept = [c for c in clips if c.id not in avoided]
    return kept or clips


def replan_labels(remaining: Sequence[str], source: SkillSource, state: StartState, *, method: str = "choreo",
                  config: ComposerConfig = DEFAULT_CONFIG, asset_id: str | None = None,
                  avoid: Sequence[str] = ()) -> Composed:
    """Compose ``remaining`` (the interrupted skill first) from ``source``, starting at ``state``.

    The assets in ``avoid`` (the one the robot fell in) are left out of every label that has
    another asset: a retried skill is played by another clip of it where the library has one.

    The reference's first frame is the measured pose; its skill segments are ``remaining``, in
    order; the boundary out of the measured state is recorded like any other (index 0, from
    ``replan/measured-state``)."""
    labels = list(remaining)
    if not labels:
        raise CompositionError("nothing left to replan: the remaining plan is empty", field="plan")
    first = next((c for lab in labels for c in source.clips_for(lab)), None)
    if first is None:
        raise CompositionError(f"no admitted asset carries the label {labels[0]!r}", field="plan")
    if tuple(state.joint_names) != first.asset.trajectory.joint_names:
        raise CompositionError("measured state: its joint order differs from the library's", field="joint_names")
    clips = {label: without(source.clips_for(label), avoid) for label in dict.fromkeys(labels)}
    start = start_clip(state, first.fps, source.embodiment)
    composer = StateComposer(start, clips, standing=source.standing, profile=source.embodiment, config=config,
                             method=method)
    result = composer.compose_from_start(labels)
    return composed_asset(result, labels, source, method=method, config=config,
                          asset_id=asset_id or default_id("replan", labels))
