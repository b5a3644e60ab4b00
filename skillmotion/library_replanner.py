"""The runner's ``Replanner`` implemented with the composer: the rest of a plan from a measured state.

The runner does not import the composer (nor the composer the runner): an episode that
recovered from a predicted fall is handed a ``skillmotion_runner.recovery.state.Replanner``, and this adapter,
in the application layer, turns the runner's measured state into the composer's start state
and the composed remainder into the runner's reference.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import cast

import numpy as np

from skillmotion_composer.api import Composed
from skillmotion_composer.compose_from_state import StartState, replan_labels
from skillmotion_composer.config import DEFAULT_CONFIG, ComposerConfig
from skillmotion_composer.library_source import SkillSource
from skillmotion_runner.recovery.state import MeasuredState
from skillmotion_runner.reference import Reference


class LibraryReplanner:
    """Replans from a library's admitted skills with a composition method (CHOREO by default)."""

    def __init__(self, source: SkillSource, *, method: str = "choreo", config: ComposerConfig = DEFAULT_CONFIG) -> None:
        self.source, self.method, self.config = source, method, config
        self.last: Composed | None = None  # the latest composed remainder (its boundaries say what was chosen)

    @classmethod
    def from_library(cls, library: Path, labels: set[str] | None = None, **kwargs: object) -> LibraryReplanner:
        from skillmotion_io.library.store import Library

        config = cast(ComposerConfig, kwargs.get("config", DEFAULT_CONFIG))
        with Library(Path(library)) as lib:
            source = SkillSource.from_library(lib, labels, stand_label=config.bridge.stand_label)
            return cls(source, **kwargs)  # type: ignore[arg-type]

    def replan(self, remaining: Sequence[str], state: MeasuredState, *, name: str = "replanned",
               avoid: Sequence[str] = ()) -> Reference:
        names = self._joint_names(remaining)
        index = {n: i for i, n in enumerate(state.joint_names)}
        order = np.array([index[n] for n in names])  # the library's joint order (KeyError: a joint it lacks)
        start = StartState(joint_names=names, joint_pos=state.joint_pos[order], joint_vel=state.joint_vel[order],
                           root_pos=state.root_pos, root_quat=state.root_quat, root_lin_vel=state.root_lin_vel,
                           root_ang_vel=state.root_ang_vel)
        self.last = replan_labels(remaining, self.source, start, method=self.method, config=self.config, avoid=avoid)
        return Reference.of_asset(self.last.asset, name)

    def _joint_names(self, remaining: Sequence[str]) -> tuple[str, ...]:
        for label in remaining:
            for clip in self.source.clips_for(label):
                return clip.asset.trajectory.joint_names
        from skillmotion_composer.errors import CompositionError

        raise CompositionError(f"no admitted asset carries the label {remaining[0] if remaining else '?'!r}",
                               field="plan")
