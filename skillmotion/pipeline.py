"""The steps that combine layers, as Python functions: what the demo, ``compose --run`` and the
benchmarks build on, and what a script calls instead of the commands.

Each step does what its command does (the same library commits and the same reports beside
the library) and prints nothing: the caller decides what to show.

- :func:`convert_into_library`: source files into a library (``skillmotion convert``).
- :func:`add_standing`: the standing bridge asset (``skillmotion library add-standing``).
- :func:`add_rollouts`, :func:`add_generated`: the RL-policy and generative sources
  (``skillmotion rollout``, ``skillmotion generate``).
- :func:`compose_into`: an instruction or a label list composed from a library
  (``skillmotion compose``).
- :func:`run_reference`: one asset executed with a tracker, logged to Rerun and MCAP
  (``skillmotion run ASSET``).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

from skillmotion_io.model import SkillAsset

if TYPE_CHECKING:
    from skillmotion_composer.api import ComposeOutcome
    from skillmotion_composer.config import ComposerConfig

DEFAULT_SEGMENT_S = (3.0, 8.0)  # convert --segment: --min-seconds, --max-seconds
DEFAULT_PER_LABEL = 5  # skillmotion generate --per-label


def _sources() -> tuple[ModuleType, ModuleType]:
    """The RL-policy and the generative source packages (the one place this module imports them)."""
    from skillmotion_sources import generative, rl_policy

    return rl_policy, generative


def convert_into_library(sources: Iterable[str | Path], library: Path, *,
                         segment: bool | tuple[float, float] = False, trackability: str | None = None,
                         workers: int | None = None, scheduler: str | None = None,
                         **options: Any) -> dict[str, Any]:
    """Convert files, directories or globs into ``library``; returns the conversion report.

    ``segment``: True cuts long clips into pieces of 3-8 s (a (min, max) in seconds gives
    another range); ``trackability`` names the admission gate's physical check (``twist2``);
    ``options`` are those of :func:`skillmotion_io.ingest.convert_library.convert_sources`
    (``format_id``, ``fps``, ``levelling``, ``alias_file``, ``keep_duplicates``, ...). Names
    that do not exist are reported as failed, as ``skillmotion convert`` reports them.
    """
    from skillmotion_io.ingest.convert_job import expand_sources
    from skillmotion_io.ingest.convert_library import convert_sources

    files, missing = expand_sources([str(s) for s in sources])
    segment_range = DEFAULT_SEGMENT_S if segment is True else ((segment[0], segment[1]) if segment else None)
    return convert_sources(files, Path(library), missing=missing, segment_range=segment_range,
                           trackability=trackability, workers=workers, scheduler=scheduler, **options)


def add_standing(library: Path, *, profile: str = "unitree_g1_29dof", seconds: float = 3.0) -> SkillAsset:
    """Admit the standing bridge asset (label ``stand``) into ``library``; returns it as added."""
    from skillmotion_io.ingest.admission import admit
    from skillmotion_io.library.store import Library
    from skillmotion_io.motion.standing import make_standing_asset

    asset = admit(make_standing_asset(profile, seconds=seconds), motion=True)
    with Library(library, mode="a") as lib:
        lib.add(asset, replace=True)
    return asset


def _write_report(doc: dict[str, Any], path: Path) -> None:
    from skillmotion_io.atomic import write_bytes_atomic

    write_bytes_atomic(path, json.dumps(doc, indent=2).encode())


def add_rollouts(library: Path, *, trackability: str | None = None, rollout_set: Path | None = None,
                 only: list[str] | None = None, workers: int = 1) -> dict[str, Any]:
    """Roll out a rollout set (default: the fixed LOCO set; ``only``: these names or globs) into
    ``library`` through the gate; returns the report, also written to ``LIBRARY/rollout_report.json``."""
    rl_policy, _ = _sources()
    doc = rl_policy.convert_rollouts(rollout_set, library, workers=workers, trackability=trackability,
                                     only=only).to_dict()
    _write_report(doc, Path(library) / "rollout_report.json")
    return doc


def add_generated(library: Path, *, trackability: str | None = None, labels: list[str] | None = None,
                  per_label: int = DEFAULT_PER_LABEL, seed: int = 0, workers: int = 1) -> dict[str, Any]:
    """Sample the built-in generative model (``labels``, default every label it knows) into ``library``
    through the gate; returns the report, also written to ``LIBRARY/generate_report.json``."""
    _, generative = _sources()
    doc = generative.convert_generated(library, per_label=per_label, seed=seed, trackability=trackability,
                                       workers=workers, generator=generative.load_diffusion(None),
                                       labels=labels).to_dict()
    _write_report(doc, Path(library) / "generate_report.json")
    return doc


def compose_into(library: Path, *, instruction: str | None = None, labels: list[str] | None = None,
                 output: Path | None = None, method: str = "choreo", planner: str = "offline",
                 config: ComposerConfig | None = None, verify: int = 0) -> ComposeOutcome:
    """Plan ``instruction`` (or take ``labels``), compose it from ``library`` and write it to ``output``
    (a file; or a library, through the admission gate). ``verify`` > 0 lets CHOREO check that many
    candidates per boundary by simulation. Returns the plan, the composition, the output and the
    asset as written."""
    from dataclasses import replace

    from skillmotion_composer.api import plan_and_compose
    from skillmotion_composer.config import DEFAULT_CONFIG
    from skillmotion_composer.transition_verifier import load_verifier

    cfg = config or DEFAULT_CONFIG
    if verify:
        cfg = replace(cfg, verify=replace(cfg.verify, candidates=verify))
    return plan_and_compose(Path(library), instruction=instruction, labels=labels, planner=planner, method=method,
                            config=cfg, verifier=load_verifier() if verify > 0 else None,
                            output=Path(output) if output else None)


def run_reference(asset: SkillAsset | str | Path, tracker: str = "twist2", *, rrd: Path | None = None,
                  mcap: Path | None = None, library: Path | None = None, seed: int = 0,
                  log_dir: Path = Path("runs")) -> dict[str, Any]:
    """Execute one asset (in memory, a file, or an id in ``library``) with ``tracker`` and return the
    episode record, as ``skillmotion run ASSET`` does: its logs go to ``rrd`` and ``mcap``, or
    when neither is given both go under ``log_dir``. A bad asset gives a record with ``error``."""
    from skillmotion_io.core.errors import UsageError
    from skillmotion_runner.jobs import RunJob, run_asset, run_job
    from skillmotion_runner.trackers import TRACKERS, is_spec_file

    if tracker not in TRACKERS and not is_spec_file(tracker):
        raise UsageError(f"unknown tracker {tracker!r}; known: {', '.join(TRACKERS)}", field="tracker")
    name = asset.id if isinstance(asset, SkillAsset) else str(asset)
    job = RunJob(asset=name, library=str(library) if library else None, tracker=tracker, seed=seed,
                 log_dir=str(log_dir), log="all", rrd=str(rrd) if rrd else None, mcap=str(mcap) if mcap else None)
    return run_asset(asset, job) if isinstance(asset, SkillAsset) else run_job(job)
