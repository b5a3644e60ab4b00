"""Generated motion as SkillMotion assets: a generative model is a motion source like a dataset.

A generator's joint-space motion becomes a canonical 30 Hz asset, levelled onto the
floor with contacts inferred, and goes through the same admission gate as library
clips. Nothing downstream can tell, and need not care, that a motion was sampled
rather than captured; provenance says so (source kind ``generative``, the model file
and its SHA-256, the label, the seed, the sampler settings), and the gate decides what
is usable. Generated motion is never cleaned up before the gate: joints beyond the
profile's limits are clipped only by the gate's own repair (recorded as evidence), or
quarantine the asset.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from skillmotion_io.converters.resample import resample_linear, resample_quat, target_times
from skillmotion_io.core.errors import ConversionError, UsageError
from skillmotion_io.embodiment_profiles import CANONICAL_PROFILE, get_profile
from skillmotion_io.ingest.admission import Trackability, admit
from skillmotion_io.model import CANONICAL_FPS, Provenance, SkillAsset
from skillmotion_io.model.execution import utc_now
from skillmotion_io.motion.build import make_asset, make_trajectory
from skillmotion_io.version import LIBRARY_VERSION
from skillmotion_sources.generative.diffusion import load_diffusion
from skillmotion_sources.generative.generator import (
    CallableGenerator,
    GeneratedMotion,
    Generator,
    GeneratorInfo,
)

CONVERTER = "skillmotion.generative"
SOURCE_KIND = "generative"


def as_generator(source: Generator | Callable | str | Path | None, *, name: str | None = None,
                 labels: Iterable[str] = (), model_file: str | Path | None = None) -> Generator:
    """A :class:`Generator` from a generator, a callable, or a model directory/card (None: the built-in model).

    A callable without ``info`` is named ``name`` (default: its ``__name__``), and
    ``model_file``, when given, is hashed into provenance.
    """
    if source is None or isinstance(source, str | Path):
        return load_diffusion(source)
    if isinstance(source, Generator):
        return source
    if callable(source):
        info = GeneratorInfo(name=name or str(getattr(source, "__name__", "generator")),
                             model_file=Path(model_file) if model_file else None)
        return CallableGenerator(fn=source, info=info, labels=tuple(labels))
    raise UsageError(f"not a generator: {type(source).__name__}", field="generator")



def _slug(text: str) -> str:
    return "-".join("".join(ch if ch.isalnum() else " " for ch in text.lower()).split()) or "motion"


def asset_id(info: GeneratorInfo, label: str, seed: int, index: int) -> str:
    """Deterministic ids: a rerun with the same generator, label and seed replaces its assets."""
    return f"generative/{_slug(info.name)}/{_slug(label)}/seed{seed}-{index:03d}"


def _canonical_joints(m: GeneratedMotion) -> np.ndarray:
    names = get_profile(CANONICAL_PROFILE).joint_names
    q = np.asarray(m.joint_pos, dtype=np.float64)
    if q.ndim != 2:
        raise ConversionError(f"joint_pos must be (T, J), not {q.shape}")
    if m.joint_names is None:
        if q.shape[1] != len(names):
            raise ConversionError(f"joint_pos has {q.shape[1]} joints; the canonical G1 order has {len(names)} "
                                  "(or pass joint_names)")
        return q
    missing = [n for n in names if n not in m.joint_names]
    if missing:
        raise ConversionError(f"the generated motion lacks joints {', '.join(missing[:4])}")
    return q[:, [m.joint_names.index(n) for n in names]]


def to_asset(motion: GeneratedMotion | Mapping[str, Any], info: GeneratorInfo, *, label: str, seed: int,
             index: int) -> SkillAsset:
    """One generated motion as a canonical 30 Hz asset, levelled onto the floor, contacts inferred (not admitted).

    Joint values are kept as generated, even beyond the profile's limits: whether they
    may be repaired is the admission gate's decision, with evidence.
    """
    m = GeneratedMotion.coerce(motion)
    q = _canonical_joints(m)
    pos = np.asarray(m.root_pos, dtype=np.float64)
    T = q.shape[0]
    quat = (np.tile([1.0, 0.0, 0.0, 0.0], (T, 1)) if m.root_quat_wxyz is None
            else np.asarray(m.root_quat_wxyz, dtype=np.float64))
    if pos.shape != (T, 3) or quat.shape != (T, 4):
        raise ConversionError(f"root_pos {pos.shape} / root_quat {quat.shape} do not match {T} frames")
    if not (np.isfinite(q).all() and np.isfinite(pos).all() and np.isfinite(quat).all()):
        raise ConversionError("the generated motion has non-finite values")
    if abs(m.fps - CANONICAL_FPS) > 1e-9:
        times = target_times(T, m.fps, CANONICAL_FPS)
        q, pos, quat = (resample_linear(q, m.fps, times), resample_linear(pos, m.fps, times),
                        resample_quat(quat, m.fps, times))
    if q.shape[0] < 2:
        raise ConversionError("a generated motion needs at least two frames")
    names = get_profile(CANONICAL_PROFILE).joint_names
    traj = make_trajectory(fps=CANONICAL_FPS, joint_names=names, joint_pos=q, root_pos=pos, root_quat_wxyz=quat)
    # imported here: forward kinematics loads MuJoCo, and importing skillmotion_sources.generative must not
    from skillmotion_io.kinematics import kinematics_for
    from skillmotion_io.motion.normalize import level_and_contacts

    traj, ground_facts = level_and_contacts(traj, kinematics_for(CANONICAL_PROFILE))
    prov = Provenance(
        source_kind=SOURCE_KIND, converter=CONVERTER, converter_version=LIBRARY_VERSION, dataset=info.name,
        original_file=info.model_file.name if info.model_file else None, original_sha256=info.sha256,
        licence=info.licence, created=utc_now(), source_fps=m.fps, source_frame_range=(0, T),
        details={"seed": seed, "label": label, "index": index, **info.details, **m.details, **ground_facts})
    return make_asset(asset_id=asset_id(info, label, seed, index), trajectory=traj, label=label, provenance=prov,
                      tags=("generated",))


def generate_assets(generator: Generator | Callable | str | Path | None = None, labels: Iterable[str] | None = None,
                    per_label: int = 8, seed: int = 0) -> list[SkillAsset]:
    """``per_label`` motions of each label (default: all the generator knows) as assets, not yet admitted.

    ``generator`` is a :class:`Generator`, a plain callable, a model directory, or None
    for the built-in diffusion model.
    """
    gen = as_generator(generator)
    chosen = list(labels) if labels else list(gen.labels)
    if not chosen:
        raise UsageError("no labels to generate: the generator declares none", field="labels")
    assets = []
    for label in chosen:
        motions = gen(label, per_label, seed)
        assets += [to_asset(m, gen.info, label=label, seed=seed, index=i) for i, m in enumerate(motions)]
    return assets


def admit_generated(asset: SkillAsset, trackability: Trackability | None = None) -> SkillAsset:
    """The library's gate with motion checks: ground penetration, limits beyond repair quarantine; skating warns."""
    return admit(asset, motion=True, trackability=trackability)

