"""The typed in-memory model of a SkillMotion asset."""

from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.model.boundary import (
    Boundary,
    BoundaryPair,
    BoundaryProfile,
    ExitFeasibility,
    compute_boundaries,
)
from skillmotion_io.model.execution import (
    Admission,
    Evidence,
    ExecutionDescriptor,
    InterfaceRequirements,
    TrackerConfig,
)
from skillmotion_io.model.semantic import MotionAttributes, Provenance, SemanticDescriptor
from skillmotion_io.model.trajectory import CANONICAL_FPS, Trajectory

__all__ = [
    "CANONICAL_FPS",
    "Admission",
    "Boundary",
    "BoundaryPair",
    "BoundaryProfile",
    "Evidence",
    "ExecutionDescriptor",
    "ExitFeasibility",
    "InterfaceRequirements",
    "MotionAttributes",
    "Provenance",
    "SemanticDescriptor",
    "SkillAsset",
    "TrackerConfig",
    "Trajectory",
    "compute_boundaries",
]
