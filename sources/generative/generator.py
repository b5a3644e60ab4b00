"""What a generator is: any ``(label, n, seed) -> motions`` callable, with what provenance records of it.

The built-in diffusion model (:mod:`skillmotion_sources.generative.diffusion`) is one; a user's
callable is wrapped by :class:`CallableGenerator`. The adapter
(:mod:`skillmotion_sources.generative.assets`) turns whatever they return into assets.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from skillmotion_io.checksums import file_sha256
from skillmotion_io.core.errors import ConversionError
from skillmotion_io.model import CANONICAL_FPS


@dataclass(frozen=True, eq=False)
class GeneratedMotion:
    """What a generator returns: joint-space motion at ``fps``, canonical joint order unless ``joint_names``.

    ``root_quat_wxyz`` may be None (upright, facing +x). ``details`` go into the
    asset's provenance (e.g. how this sample was drawn).
    """

    joint_pos: np.ndarray  # (T, J)
    root_pos: np.ndarray  # (T, 3) world, z up
    root_quat_wxyz: np.ndarray | None = None  # (T, 4)
    fps: float = CANONICAL_FPS
    joint_names: tuple[str, ...] | None = None
    details: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def coerce(cls, m: GeneratedMotion | Mapping[str, Any]) -> GeneratedMotion:
        """A :class:`GeneratedMotion` from itself or a mapping with the same keys."""
        if isinstance(m, GeneratedMotion):
            return m
        if not isinstance(m, Mapping) or "joint_pos" not in m or "root_pos" not in m:
            raise ConversionError("a generated motion needs joint_pos (T, 29) and root_pos (T, 3)")
        quat = m.get("root_quat_wxyz", m.get("root_quat"))
        return cls(joint_pos=np.asarray(m["joint_pos"]), root_pos=np.asarray(m["root_pos"]),
                   root_quat_wxyz=None if quat is None else np.asarray(quat), fps=float(m.get("fps", CANONICAL_FPS)),
                   joint_names=tuple(m["joint_names"]) if m.get("joint_names") is not None else None,
                   details=dict(m.get("details", {})))


@dataclass(frozen=True)
class GeneratorInfo:
    """Where a generator's motion comes from, for provenance: a model file is named and hashed."""

    name: str  # the asset id's second part and the provenance dataset
    model_file: Path | None = None
    licence: str | None = None
    details: dict[str, Any] = field(default_factory=dict)  # e.g. sampler settings, model card id

    @cached_property
    def sha256(self) -> str | None:
        return None if self.model_file is None else file_sha256(self.model_file)


@runtime_checkable
class Generator(Protocol):
    """A motion source: ``generator(label, n, seed)`` returns ``n`` motions of skill ``label``.

    The same arguments must give the same motions (asset ids and provenance promise
    it). ``info`` says what to record in provenance; ``labels`` which labels it knows.
    Plain callables are wrapped by :func:`as_generator`.
    """

    @property
    def info(self) -> GeneratorInfo: ...

    @property
    def labels(self) -> tuple[str, ...]: ...

    def __call__(self, label: str, n: int, seed: int) -> Sequence[GeneratedMotion | Mapping[str, Any]]: ...


@dataclass(frozen=True, eq=False)
class CallableGenerator:
    """A plain ``(label, n, seed) -> motions`` callable as a :class:`Generator`."""

    fn: Callable[[str, int, int], Sequence[GeneratedMotion | Mapping[str, Any]]]
    info: GeneratorInfo
    labels: tuple[str, ...] = ()

    def __call__(self, label: str, n: int, seed: int) -> Sequence[GeneratedMotion | Mapping[str, Any]]:
        return self.fn(label, n, seed)

