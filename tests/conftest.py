from __future__ import annotations

import os
from pathlib import Path

import pytest

from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.synthetic import generated_clip

REPO = Path(__file__).resolve().parents[1]
SHARED_MOTIONS = Path(os.environ.get("SKILLMOTION_MOTIONS", REPO.parent / "shared" / "motions"))


@pytest.fixture
def wave() -> SkillAsset:
    return generated_clip("wave", seconds=3.0, seed=1, created="2026-01-01T00:00:00Z")


@pytest.fixture
def walk() -> SkillAsset:
    return generated_clip("walk_forward", seconds=3.0, seed=2, created="2026-01-01T00:00:00Z")


@pytest.fixture
def shared_motions() -> Path:
    if not (SHARED_MOTIONS / "g1_moves").is_dir():
        pytest.skip(f"real motion data not present at {SHARED_MOTIONS}")
    return SHARED_MOTIONS
