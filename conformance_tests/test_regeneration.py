"""The committed vectors are exactly what spec/tools/generate_vectors.py produces."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from skillmotion_spec import CONFORMANCE_DIR, SPEC_DIR


def _files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != ".lock"}


@pytest.mark.slow
def test_generator_reproduces_committed_vectors_byte_for_byte(tmp_path: Path):
    spec = importlib.util.spec_from_file_location("generate_vectors", SPEC_DIR / "tools" / "generate_vectors.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.generate(tmp_path)
    committed, fresh = _files(CONFORMANCE_DIR), _files(tmp_path)
    assert sorted(committed) == sorted(fresh)
    changed = [name for name in committed if committed[name] != fresh[name]]
    assert not changed, f"vectors differ from a fresh generation: {changed[:10]}"
