from __future__ import annotations

import os
from pathlib import Path

import pytest

from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.motion.synthetic import generated_clip

REPO = Path(__file__).resolve().parents[1]
SHARED_MOTIONS = Path(os.environ.get("SKILLMOTION_MOTIONS", REPO.parent / "shared" / "motions"))
TWIST2_DIR = SHARED_MOTIONS.parent / "trackers" / "twist2"
# the TWIST2 policy is on no package registry: the copy beside the motions serves as the asset manager's mirror
if TWIST2_DIR.is_dir():
    os.environ.setdefault("SKILLMOTION_ASSET_MIRROR", str(TWIST2_DIR))


@pytest.fixture
def wave() -> SkillAsset:
    return generated_clip("wave", seconds=3.0, seed=1, created="2026-01-01T00:00:00Z")


@pytest.fixture
def walk() -> SkillAsset:
    return generated_clip("walk_forward", seconds=3.0, seed=2, created="2026-01-01T00:00:00Z")


@pytest.fixture(scope="session")
def shared_motions() -> Path:
    if not (SHARED_MOTIONS / "g1_moves").is_dir():
        pytest.skip(f"real motion data not present at {SHARED_MOTIONS}")
    return SHARED_MOTIONS


@pytest.fixture(scope="session")
def twist2_policy() -> Path:
    """The TWIST2 policy through the asset manager (mirror: ../shared/trackers/twist2)."""
    from skillmotion_io.assets import asset_path
    from skillmotion_io.core.errors import AssetError

    try:
        return asset_path("twist2")
    except AssetError as exc:
        pytest.skip(f"TWIST2 policy not available: {exc}")


@pytest.fixture(scope="session")
def model_path() -> Path:
    """The G1 MJCF (with meshes) through the asset manager; skips where it cannot be fetched."""
    from skillmotion_io.assets import robot_model_path
    from skillmotion_io.core.errors import SkillMotionError

    try:
        return robot_model_path("unitree_g1_29dof")
    except SkillMotionError as e:  # not cached and not fetchable here
        pytest.skip(f"G1 model not available: {e}")


@pytest.fixture(scope="session")
def labelled_library(shared_motions):
    """Build a library of real clips under the given labels, plus the standing asset: ``build(path, clips)``
    with ``clips`` mapping a label to paths under the motion folder."""
    from dataclasses import replace

    from skillmotion_io.ingest.admission import admit
    from skillmotion_io.ingest.convert_job import SourceFile, convert_file
    from skillmotion_io.library.store import Library
    from skillmotion_io.motion.standing import make_standing_asset

    def build(path: Path, clips: dict[str, list[str]]) -> Path:
        with Library(path, mode="a") as lib:
            for label, rels in clips.items():
                for rel in rels:
                    res = convert_file(SourceFile(path=shared_motions / rel, dataset=rel.split("/")[0],
                                                  licence=None, explicit=True))
                    assert res.error is None, res.error
                    lib.add_many([a.replace(semantic=replace(a.semantic, label=label)) for a in res.assets])
            lib.add(admit(make_standing_asset(), motion=True))
        return path

    return build


def pytest_collection_modifyitems(config, items):
    """Tests marked ``golden`` hold figures measured under the locked versions (requirements/lock.txt).
    Under other versions (``make test-latest``) they are expected to differ: they report as xfail, with the
    versions, under their own heading, instead of failing without explanation."""
    from lockfile import drift

    moved = drift()
    if not moved:
        return
    reason = "golden figures hold for the locked versions; installed: " + ", ".join(moved)
    for item in items:
        if item.get_closest_marker("golden") is not None:
            item.add_marker(pytest.mark.xfail(reason=reason, strict=False))
