"""What one ``skillmotion bench long-horizon`` invocation runs: tasks, trackers, trial seeds, perturbation.

The options combine as follows. ``--lengths`` keeps the manifest's tasks of those plan lengths and,
with ``--extended N``, adds N seeded tasks per length (``tasks.extended``), so ``--lengths 16,32
--extended 20`` runs 40 longer plans and no manifest task. ``--seeds K`` runs every (task, method,
tracker) K times, trial seeds ``--seed`` .. ``--seed + K - 1``, each with 0.02 rad of initial
joint noise (``--trial-noise`` sets it, so that one trial seed of a K-seed run can be run alone)
and its own perturbation draw (the same for every method of a task). ``--budget
small`` is a reduced run: 3 tasks per manifest length and 3 seeds unless given.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from skillmotion_bench import tasks as task_mod

TRIAL_NOISE_RAD = 0.02  # initial joint noise of repeated trials
BUDGETS = {"full": {}, "small": {"limit": 3, "seeds": 3}}
MAIN_TRACKER = "twist2"


@dataclass(frozen=True, kw_only=True)
class Protocol:
    trackers: tuple[str, ...]
    seeds: tuple[int, ...]
    perturb: str
    joint_noise_rad: float
    limit: int
    lengths: tuple[int, ...] | None
    extended: int
    budget: str

    @property
    def suffix(self) -> str:
        """The report-name suffix: what sets this run apart from the nominal one-seed TWIST2 run."""
        parts = [self.perturb] if self.perturb != "nominal" else []
        parts += [f"x{len(self.seeds)}"] if len(self.seeds) > 1 else []
        parts += [t.replace("-", "_") for t in self.trackers] if self.trackers != (MAIN_TRACKER,) else []
        parts += [self.budget] if self.budget != "full" else []
        return "".join(f"_{p}" for p in parts)

    def select(self, manifest_tasks: list[dict], labels: list[str]) -> list[dict]:
        """The manifest's tasks this run keeps, then its extended ones."""
        tasks = manifest_tasks
        if self.lengths:
            tasks = [t for t in tasks if len(t["plan"]) in self.lengths]
        if self.limit:
            tasks = [t for L in sorted({len(t["plan"]) for t in tasks})
                     for t in [x for x in tasks if len(x["plan"]) == L][:self.limit]]
        if self.extended:
            tasks = tasks + task_mod.extended(labels, self.extended, list(self.lengths) if self.lengths else None)
        return tasks

    def meta(self) -> dict[str, Any]:
        return {"trackers": list(self.trackers), "seeds": list(self.seeds), "perturb": self.perturb,
                "joint_noise_rad": self.joint_noise_rad, "budget": self.budget}


def from_args(args: Any) -> Protocol:
    """The protocol of parsed ``bench long-horizon`` options (a usage error for a bad value)."""
    from skillmotion_io.core.errors import UsageError
    from skillmotion_runner.perturb import perturbation_profile
    from skillmotion_runner.trackers import TRACKERS, is_spec_file

    budget = BUDGETS[getattr(args, "budget", None) or "full"]
    trackers = tuple(t.strip() for t in str(getattr(args, "tracker", MAIN_TRACKER)).split(",") if t.strip())
    unknown = [t for t in trackers if t not in TRACKERS and not is_spec_file(t)]
    if unknown or not trackers:
        raise UsageError(f"unknown tracker {unknown[0] if unknown else ''!r}; known: {', '.join(TRACKERS)}",
                         field="tracker")
    perturb = getattr(args, "perturb", None) or "nominal"
    perturbation_profile(perturb)
    k = getattr(args, "seeds", None) or budget.get("seeds", 1)
    if k < 1:
        raise UsageError("--seeds must be at least 1", field="seeds")
    lengths = getattr(args, "lengths", None)
    try:
        parsed = tuple(sorted({int(x) for x in str(lengths).split(",") if x.strip()})) if lengths else None
    except ValueError:
        raise UsageError(f"--lengths takes plan lengths separated by commas (e.g. 2,3 or 16,32), not {lengths!r}",
                         field="lengths") from None
    if parsed and min(parsed) < 2:
        raise UsageError("a plan length must be at least 2 (one boundary)", field="lengths")
    seed = int(getattr(args, "seed", 0) or 0)
    noise = getattr(args, "trial_noise", None)
    if noise is not None and not 0.0 <= noise <= 0.5:
        raise UsageError(f"--trial-noise is a joint noise std in rad, 0 to 0.5, not {noise}", field="trial_noise")
    return Protocol(trackers=trackers, seeds=tuple(range(seed, seed + k)), perturb=perturb,
                    joint_noise_rad=(TRIAL_NOISE_RAD if k > 1 else 0.0) if noise is None else float(noise),
                    limit=getattr(args, "limit", 0) or budget.get("limit", 0), lengths=parsed,
                    extended=getattr(args, "extended", 0) or 0, budget=getattr(args, "budget", None) or "full")
