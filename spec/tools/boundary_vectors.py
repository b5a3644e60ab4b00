"""Conformance vectors for a composition boundary's transition record (SPEC.md section 5).

A composer that chooses each boundary's transition by estimated risk records the kind chosen
(``decision``: a ``blend`` here), its half-life, the risk estimate and its source, and the
conditions in ``composition.config``. One valid vector carries all of them; one invalid vector
gives a ``risk`` without its ``risk_source`` (``SKM201``). ``generate_vectors.py`` calls
``write`` after its own tables; like them, the expected codes are stated, never a validator's
output.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from generate_vectors import clip, routed, write_meta

from skillmotion_io.codecs import write_asset
from skillmotion_io.model import SkillAsset


def risk_blend() -> SkillAsset:
    """The routed composition of ``generate_vectors.routed`` with its seam a blend chosen by risk under
    sim2real: half-life 0.1 s, risk 0.21 % by the prior model."""
    asset = routed(clip("wave"))
    prov = asset.semantic.provenance
    comp = prov.composition
    assert comp is not None
    segments = tuple(replace(s, kind="blend", name="blend into wave") if s.kind == "seam" else s for s in comp.segments)
    boundaries = tuple(replace(b, decision="blend", half_life_s=0.1, risk=0.0021,
                               risk_source="prior-1:perturbed(sim2real):twist2") for b in comp.boundaries)
    comp = replace(comp, segments=segments, boundaries=boundaries, config={**comp.config, "conditions": "sim2real"})
    return asset.replace(semantic=replace(asset.semantic, provenance=replace(prov, composition=comp)))


def _drop_risk_source(m: dict) -> None:
    del m["semantic"]["provenance"]["composition"]["boundaries"][0]["risk_source"]


def write(out: Path, result: dict[str, dict[str, list[str]]]) -> None:
    """Write the vectors under ``out``/valid and ``out``/invalid with their expected codes, adding them to
    ``result`` (by kind)."""
    vectors: tuple[tuple[str, str, list[str], Callable[[dict], None] | None], ...] = (
        ("valid", "risk_blend_boundary.skm.zarr", [], None),
               ("invalid", "SKM201_risk_without_source.skm.zarr", ["SKM201"], _drop_risk_source))
    for kind, name, codes, edit in vectors:
        p = out / kind / name
        write_asset(risk_blend(), p)
        if edit is not None:
            write_meta(p, edit)
        for lock in p.rglob(".lock"):
            lock.unlink()
        (out / kind / f"{name}.expected.json").write_text(json.dumps(sorted(set(codes))) + "\n")
        result[kind][name] = codes
