"""The policy a rollout runs: any runner tracker that reads a velocity command, with its weights file.

The weights file is named and hashed into every rollout's provenance; :func:`cached_source`
keeps one loaded policy per process (workers rebuild it by name), because loading a
policy session takes longer than a short rollout.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

from skillmotion_io.checksums import file_sha256
from skillmotion_io.core.errors import UsageError
from skillmotion_runner.trackers.base import Tracker, TrackerSpec

DEFAULT_POLICY = "holosoma-loco"


@dataclass(frozen=True, eq=False)
class PolicySource:
    """A policy that produces PD targets from proprioception and a command, with its weights file.

    ``policy`` is any :class:`skillmotion_runner.trackers.base.Tracker`; its ``spec`` gives the physics
    dt, decimation (control rate), PD gains, effort limits, armature and default pose the
    rollout uses. The command reaches it through the reference it is reset with, a
    :class:`skillmotion_sources.rl_policy.schedule.CommandReference`: ``reset(reference, proprio)`` once,
    then ``act(t, proprio) -> (pd_targets, raw_action)`` every control step, where
    ``reference.at(t).root_lin_vel[:2]`` is (vx, vy) in the heading frame and
    ``reference.at(t).root_ang_vel[2]`` the yaw rate (also ``reference.command(t)``).

    - holosoma LOCO (built in) reads it so already, unchanged.
    - Your own ONNX/TorchScript policy without Python: a declarative spec
      (``runner/trackers/declarative.py``) whose observation uses ``ref_root_lin_vel_local_xy``
      for (vx, vy) and ``ref_yaw_rate_local`` for the yaw rate. The declarative terms have
      no gait clock, so a policy that needs phase inputs (as LOCO does) needs a Tracker
      subclass instead.

    ``policy_file`` is hashed into provenance; ``name`` is how :meth:`named` builds the
    source again (worker processes do).
    """

    policy: Tracker
    policy_file: Path
    dataset: str
    licence: str | None = None
    name: str = ""

    @property
    def spec(self) -> TrackerSpec:
        return self.policy.spec

    @cached_property
    def sha256(self) -> str:
        return file_sha256(self.policy_file)

    @classmethod
    def named(cls, name: str = DEFAULT_POLICY, policy_path: Path | None = None) -> PolicySource:
        """A registered tracker (e.g. ``holosoma-loco``) or a declarative spec file (``.json``)."""
        from skillmotion_runner.trackers import is_spec_file, make_tracker

        policy = make_tracker(name, policy_path)
        licence = None
        if policy_path is not None:
            file = Path(policy_path)
        elif is_spec_file(name):
            from skillmotion_runner.trackers.declarative import resolve_policy

            doc = json.loads(Path(name).read_text())
            file = resolve_policy(doc["policy"], Path(name))
        elif name.startswith("holosoma-"):
            from skillmotion_io.assets import asset_path
            from skillmotion_io.assets.manager import get_package
            from skillmotion_runner.trackers.holosoma import PACKAGE, POLICY_FILES

            file, licence = asset_path(PACKAGE, POLICY_FILES[name]), get_package(PACKAGE).licence
        else:
            raise UsageError(f"tracker {name!r} has no known policy file: pass policy_path", field="policy")
        return cls(policy=policy, policy_file=file, dataset=policy.spec.name, licence=licence, name=name)


@lru_cache(maxsize=4)
def cached_source(name: str = DEFAULT_POLICY, policy_path: str | None = None) -> PolicySource:
    """One source per process: loading a policy session takes longer than a short rollout."""
    return PolicySource.named(name, Path(policy_path) if policy_path else None)
