"""Write with each codec, read back, write with each other codec: arrays and metadata survive."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from conformance_vectors import vectors
from skillmotion_io.codecs import write_asset
from skillmotion_io.io import read_asset
from skillmotion_io.library.store import Library
from skillmotion_io.model.asset import SkillAsset

CODECS = ("skm.zarr", "skm.zip", "mcap", "skm-lib")
SOURCES = [v for v, codes in vectors("valid") if not codes and not v.name.endswith(".skm-lib")]


def _write_read(asset: SkillAsset, codec: str, where: Path) -> SkillAsset:
    path = where / f"asset.{codec}"
    if codec == "skm-lib":
        with Library(path, mode="a") as lib:
            lib.add(asset, replace=True)
        return Library(path).get(asset.id)
    write_asset(asset, path)
    return read_asset(path, check="full")


def _assert_same(a: SkillAsset, b: SkillAsset) -> None:
    arrays_a, arrays_b = a.trajectory.arrays(), b.trajectory.arrays()
    assert list(arrays_a) == list(arrays_b)
    for name in arrays_a:
        assert arrays_a[name].dtype == arrays_b[name].dtype, name
        assert arrays_a[name].shape == arrays_b[name].shape, name
        assert arrays_a[name].tobytes() == arrays_b[name].tobytes(), f"{name} differs"
    assert a.to_metadata() == b.to_metadata()


@pytest.mark.slow
@pytest.mark.parametrize("source", SOURCES, ids=[s.name for s in SOURCES])
@pytest.mark.parametrize(("first", "second"), list(itertools.product(CODECS, CODECS)))
def test_write_read_matrix(source: Path, first: str, second: str, tmp_path: Path):
    original = read_asset(source, check="full")
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    once = _write_read(original, first, tmp_path / "a")
    twice = _write_read(once, second, tmp_path / "b")
    _assert_same(original, once)
    _assert_same(original, twice)
    assert np.array_equal(twice.trajectory.root_quat_wxyz(), original.trajectory.root_quat_wxyz())
