"""Embodiment profiles: joint order, limits and conventions of a robot, from spec/profiles/."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

from skillmotion_io.core.errors import ProfileError
from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_spec import PROFILE_DIR

CANONICAL_PROFILE = "unitree_g1_29dof"


_NONE = codec(omit="none")


@dataclass(frozen=True, kw_only=True)
class JointSpec(JsonRecord, coerce=False):
    name: str
    lower: float
    upper: float
    velocity_limit: float | None = field(default=None, metadata=_NONE)
    effort_limit: float | None = field(default=None, metadata=_NONE)
    default: float = 0.0


@dataclass(frozen=True, kw_only=True)
class EmbodimentProfile(JsonRecord, coerce=False):
    """A robot's joint set in order, with limits, root and contact bodies.

    Read from a profile document (``from_dict``), which holds more than this (its conventions, its
    kinematic model, its source); ``to_dict`` writes what it holds, under the document's keys.
    """

    name: str = field(metadata=codec(key="profile"))
    version: str = field(metadata=codec(key="profile_version"))
    robot: str
    root_body: str
    contact_bodies: tuple[str, str]
    joints: tuple[JointSpec, ...]
    body_names: tuple[str, ...] = ()
    default_root_height: float | None = field(default=None, metadata=_NONE)
    canonical_profile: str | None = field(default=None, metadata=_NONE)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    @property
    def lower(self) -> np.ndarray:
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        return np.array([j.upper for j in self.joints])

    @property
    def velocity_limits(self) -> np.ndarray:
        return np.array([j.velocity_limit if j.velocity_limit else np.inf for j in self.joints])

    @property
    def default_pose(self) -> np.ndarray:
        return np.array([j.default for j in self.joints])


def available_profiles() -> tuple[str, ...]:
    return tuple(sorted(p.name.removesuffix(".json") for p in PROFILE_DIR.glob("*.json")))


@cache
def get_profile(name: str) -> EmbodimentProfile:
    """The registered profile ``name``; raises ProfileError (SKM401) when unknown."""
    path: Path = PROFILE_DIR / f"{name}.json"
    if not name.replace("_", "").isalnum() or not path.is_file():
        raise ProfileError(f"unknown embodiment profile {name!r}; known: {', '.join(available_profiles())}",
                           field="execution.embodiment")
    return EmbodimentProfile.from_dict(json.loads(path.read_text()))
