"""From a plan and a library to a composed SkillMotion asset (source kind ``composed``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from skillmotion_composer.compose import Composer, ComposeResult
from skillmotion_composer.config import DEFAULT_CONFIG, ComposerConfig
from skillmotion_composer.errors import CompositionError
from skillmotion_composer.library_source import LibrarySkills, SkillSource
from skillmotion_composer.plan import Plan
from skillmotion_composer.reference_metrics import reference_metrics
from skillmotion_composer.transition_verifier import TransitionVerifier
from skillmotion_io.model import Provenance, SkillAsset
from skillmotion_io.model.composition import Composition
from skillmotion_io.model.execution import utc_now
from skillmotion_io.motion.build import make_asset
from skillmotion_io.validation.validator import validate_asset
from skillmotion_io.version import LIBRARY_VERSION


@dataclass(frozen=True)
class Composed:
    asset: SkillAsset
    result: ComposeResult
    metrics: dict
    findings: tuple = ()  # the validator's error findings, kept when ``validate=False`` let them through


def default_id(method: str, labels: list[str]) -> str:
    """``composed/METHOD/walk+squat+...``, within the id pattern (long plans end in a digest)."""
    import hashlib
    import re

    body = "+".join(re.sub(r"[^A-Za-z0-9._-]+", "_", label) for label in labels)
    if len(body) > 200:
        body = body[:180] + "+" + hashlib.sha256(body.encode()).hexdigest()[:12]
    return f"composed/{method}/{body}"


def compose_labels(labels: list[str], source: SkillSource, *, method: str = "choreo",
                   config: ComposerConfig = DEFAULT_CONFIG, instruction: str | None = None,
                   asset_id: str | None = None, verifier: TransitionVerifier | None = None,
                   validate: bool = True, fixed_assets: Mapping[str, str] | None = None) -> Composed:
    """Compose ``labels`` from ``source``; with ``config.verify.candidates`` > 0 and a ``verifier``
    (``skillmotion_composer.transition_verifier.load_verifier()``), CHOREO checks close or unproven candidates by simulation.

    The composed asset is validated and refused (``CompositionError``) when invalid; ``validate=False``
    (the benchmark's "without bridge validation" ablation only) returns it anyway, with the
    validator's error findings in ``Composed.findings``. ``fixed_assets`` (label -> asset id) narrows a
    label's assets to that one (the benchmark's fixed-asset protocol): the method still chooses exits
    and entries within it."""
    clips = {label: source.clips_for(label) for label in dict.fromkeys(labels)}
    for label, aid in (fixed_assets or {}).items():
        if label in clips:
            clips[label] = [c for c in clips[label] if c.id == aid]
            if not clips[label]:
                raise CompositionError(f"asset {aid!r} does not serve {label!r}", field="fixed_assets")
    composer = Composer(clips, standing=source.standing, profile=source.embodiment, config=config, method=method,
                        verifier=verifier)
    result = composer.compose(list(labels))
    return composed_asset(result, labels, source, method=method, config=config, instruction=instruction,
                          asset_id=asset_id, validate=validate)


def composed_asset(result: ComposeResult, labels: Sequence[str], source: SkillSource, *, method: str,
                   config: ComposerConfig, instruction: str | None = None, asset_id: str | None = None,
                   validate: bool = True) -> Composed:
    """The composed asset of ``result`` (its composition recorded in the provenance), validated as
    ``compose_labels`` says."""
    composition = Composition(method=method, plan=tuple(labels), segments=result.segments,
                              boundaries=result.boundaries, instruction=instruction, config=config.to_dict())
    prov = Provenance(source_kind="composed", converter=f"skillmotion.composer/{method}", converter_version=LIBRARY_VERSION,
                      created=utc_now(), parents=tuple(dict.fromkeys(result.chosen)), composition=composition)
    asset = make_asset(asset_id=asset_id or default_id(method, list(labels)), trajectory=result.trajectory,
                       label="composed", aliases=tuple(dict.fromkeys(labels)), provenance=prov,
                       embodiment=source.embodiment)
    report = validate_asset(asset)
    if not report.is_valid() and validate:
        raise CompositionError(f"the composed reference is not a valid asset: {report.findings[0].message}",
                               field=report.findings[0].field)
    errors = tuple(f for f in report.findings if f.severity.name == "ERROR")
    return Composed(asset=asset, result=result, metrics=reference_metrics(asset), findings=errors)


@dataclass(frozen=True)
class ComposeOutcome:
    """What one composition did: the plan, the composed reference, where it went and the asset as written."""

    plan: Plan
    composed: Composed
    output: Path | None
    written: SkillAsset  # with its admission when written into a library; else the composed asset
    notes: tuple[str, ...] = ()  # about how the library was read (e.g. assets without boundary profiles)


def plan_and_compose(library: Path | LibrarySkills, *, instruction: str | None = None,
                     labels: Sequence[str] | None = None, planner: str = "offline", method: str = "choreo",
                     config: ComposerConfig = DEFAULT_CONFIG, verifier: TransitionVerifier | None = None,
                     output: Path | None = None) -> ComposeOutcome:
    """Plan ``instruction`` (with ``planner``), or resolve ``labels``, against ``library``'s vocabulary,
    compose the plan from its admitted assets and, given ``output``, write the result there
    (:func:`write_composed`): what ``skillmotion compose`` does. ``library`` is a path (opened for this
    composition) or an open library's :class:`LibrarySkills`, which serves many compositions and keeps
    what each screened."""
    from skillmotion_io.core.errors import UsageError
    from skillmotion_io.library.store import Library

    if not labels and not (instruction or "").strip():
        raise UsageError("give an instruction or --plan label1,label2,...")
    if isinstance(library, LibrarySkills):
        plan, composed, notes = _compose_plan(library, instruction, labels, planner, method, config, verifier)
    else:
        with Library(library) as lib:  # the spliced clips read their frames from the open library
            skills = LibrarySkills(lib, stand_label=config.bridge.stand_label)
            plan, composed, notes = _compose_plan(skills, instruction, labels, planner, method, config, verifier)
    written = write_composed(composed.asset, output) if output else composed.asset
    return ComposeOutcome(plan=plan, composed=composed, output=output, written=written, notes=notes)


def _compose_plan(skills: LibrarySkills, instruction: str | None, labels: Sequence[str] | None, planner: str,
                  method: str, config: ComposerConfig, verifier: TransitionVerifier | None
                  ) -> tuple[Plan, Composed, tuple[str, ...]]:
    from skillmotion_composer.planner import make_planner, plan_from_labels
    from skillmotion_io.core.errors import UsageError

    if skills.stand_label != config.bridge.stand_label:
        raise UsageError(f"the library is served with standing label {skills.stand_label!r}, the configuration "
                         f"bridges through {config.bridge.stand_label!r}", field="stand_label")
    plan = (plan_from_labels(list(labels), skills.vocabulary) if labels
            else make_planner(planner).plan(instruction or "", skills.vocabulary))
    source = skills.source(set(plan.labels))
    composed = compose_labels(plan.labels, source, method=method, config=config, instruction=instruction,
                              verifier=verifier)
    return plan, composed, source.notes


def write_composed(asset: SkillAsset, out: Path) -> SkillAsset:
    """Write a composed asset; into a library (an existing one, or a ``.skm-lib`` path) it goes through
    the admission gate first, so that ``skillmotion run LIB`` runs it like any other asset.

    Returns the asset as written (with its admission when written into a library).
    """
    from skillmotion_io.codecs import write_asset
    from skillmotion_io.ingest.admission import admit_composed
    from skillmotion_io.library.store import Library, is_library

    if is_library(out) or out.suffix == ".skm-lib":
        asset = admit_composed(asset)
        with Library(out, mode="a") as lib:
            lib.add(asset, replace=True)
    else:
        write_asset(asset, out)
    return asset
