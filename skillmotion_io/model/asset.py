"""M = (τ, z, b_in, b_out, e): one versioned skill asset."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from skillmotion_io.model.boundary import BoundaryPair
from skillmotion_io.model.execution import ExecutionDescriptor
from skillmotion_io.model.semantic import SemanticDescriptor
from skillmotion_io.model.trajectory import Trajectory
from skillmotion_io.version import FORMAT_VERSION


@dataclass(frozen=True, kw_only=True, eq=False)
class SkillAsset:
    """A skill: its trajectory, what it is, how to enter and leave it, how to execute it.

    Writers always write the format version of this implementation; unknown fields of a
    newer minor version are not carried (SPEC.md section 7).
    """

    id: str
    trajectory: Trajectory
    semantic: SemanticDescriptor
    boundary: BoundaryPair
    execution: ExecutionDescriptor
    must_understand: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        return self.semantic.label

    @property
    def status(self) -> str:
        return self.execution.admission.status

    def to_metadata(self) -> dict[str, Any]:
        meta: dict[str, Any] = {"format_version": FORMAT_VERSION, "id": self.id}
        if self.must_understand:
            meta["must_understand"] = list(self.must_understand)
        meta["trajectory"] = self.trajectory.to_dict()
        meta["semantic"] = self.semantic.to_dict()
        meta["boundary"] = self.boundary.to_dict()
        meta["execution"] = self.execution.to_dict()
        return meta

    @classmethod
    def from_parts(cls, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> SkillAsset:
        """Build from validated metadata and arrays (see ``skillmotion_io.io.read_asset``)."""
        return cls(
            id=meta["id"],
            trajectory=Trajectory.from_dict(meta["trajectory"], arrays),
            semantic=SemanticDescriptor.from_dict(meta["semantic"]),
            boundary=BoundaryPair.from_dict(meta["boundary"]),
            execution=ExecutionDescriptor.from_dict(meta["execution"]),
            must_understand=tuple(meta.get("must_understand", ())),
        )

    def replace(self, **changes: Any) -> SkillAsset:
        return replace(self, **changes)
