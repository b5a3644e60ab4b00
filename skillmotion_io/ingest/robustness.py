"""Robustness evidence (SPEC.md section 7.2): the interface, implemented by the runner.

A ``perturbed_trackability`` entry of ``admission.evidence`` says how many of K seeded draws of a
perturbation profile a tracker got through an asset. It is not an admission check: the gate's rule
(``skillmotion_io.ingest.admission.decide_admission``) reads only ``physical_trackability``, so an
asset that falls under pushes stays admitted; a composer told the conditions execution will meet
ranks it lower. Checks register under the entry-point group ``skillmotion.robustness_checks`` (the
runner registers ``mujoco``); this package never imports a simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Protocol

from skillmotion_io.core.errors import UsageError
from skillmotion_io.ingest.admission import TrackabilityResult
from skillmotion_io.model import Admission, Evidence, SkillAsset
from skillmotion_io.validation.evidence_checks import RAN, ROBUSTNESS_CHECK

ENTRY_POINT_GROUP = "skillmotion.robustness_checks"


@dataclass(frozen=True)
class RobustnessSpec:
    """Which robustness check to run: the tracker, the perturbation profile and how many draws of it."""

    tracker: str
    conditions: str
    draws: int
    seed: int = 0  # the draws' seeds are seed .. seed + draws - 1

    def __post_init__(self) -> None:
        if self.conditions == "nominal":
            raise UsageError("robustness evidence is for a perturbation profile, not 'nominal' (the gate's check "
                             "is the nominal one)", field="conditions")
        if self.draws < 1:
            raise UsageError(f"--draws must be at least 1, not {self.draws}", field="draws")


class RobustnessCheck(Protocol):
    def __call__(self, asset: SkillAsset) -> TrackabilityResult:
        """The asset under the spec's draws: a ``perturbed_trackability`` evidence entry (no exit feasibility)."""


def _registered(name: str) -> Any:
    from importlib.metadata import entry_points

    found = {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}
    if name not in found:
        raise UsageError(f"no robustness check {name!r} is installed (known: {', '.join(sorted(found)) or 'none'})",
                         field="conditions")
    return found[name].load()


def validate_spec(spec: RobustnessSpec, name: str = "mujoco") -> None:
    """A usage error where the registered check ``name`` does not know ``spec.conditions`` (checked before any
    work, without building a policy session)."""
    _registered(name).validate(spec)


@lru_cache(maxsize=8)
def cached_robustness_check(spec: RobustnessSpec, name: str = "mujoco") -> RobustnessCheck:
    """The registered check ``name`` for ``spec``, built once per process (it holds a policy session)."""
    check: RobustnessCheck = _registered(name)(spec)
    return check


def is_robustness(e: Evidence, tracker: str | None = None, conditions: str | None = None) -> bool:
    """Whether ``e`` is robustness evidence that ran (for ``tracker`` and ``conditions``, when given)."""
    return e.check == ROBUSTNESS_CHECK and e.result in RAN and (tracker is None or e.measured.get("tracker") == tracker) \
        and (conditions is None or e.measured.get("conditions") == conditions)


def survival(evidence: tuple[Evidence, ...] | list[Evidence], tracker: str, conditions: str) -> float | None:
    """The share of draws ``tracker`` got through the asset under ``conditions``, pooled over every entry
    for them (None: no such evidence)."""
    runs = [e.measured for e in evidence if is_robustness(e, tracker, conditions)]
    draws = sum(int(m.get("draws", 0)) for m in runs)
    return sum(int(m.get("survived", 0)) for m in runs) / draws if draws else None


def trackers_with_robustness(admission: Admission, conditions: str) -> set[str]:
    """The trackers an asset carries robustness evidence from under ``conditions``."""
    return {str(e.measured.get("tracker")) for e in admission.evidence if is_robustness(e, conditions=conditions)}
