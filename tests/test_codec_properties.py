"""Property tests: every codec and the library store give back what was written.

Assets come from the public strategies (skillmotion_io.testing.strategies): both G1
profiles, 2-40 frames, several rates, float32 and float64, with and without body arrays,
contacts and a composition table. A round trip must return the same metadata, arrays of
the declared dtype with the same bytes, the same content checksum, and a valid report.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skillmotion_io.codecs import load_raw, write_asset
from skillmotion_io.io import read_asset
from skillmotion_io.library.store import Library
from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.model.trajectory import content_sha256
from skillmotion_io.testing.strategies import PROFILES, assets
from skillmotion_io.validation import validate_asset
from skillmotion_io.validation.validator import ValidationOptions, validate_path

SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
ANY_ASSET = assets(profile_name=st.sampled_from(PROFILES))


def assert_same(back: SkillAsset, asset: SkillAsset) -> None:
    traj = asset.trajectory
    dtype = np.dtype(traj.dtype)
    assert back.to_metadata() == asset.to_metadata()
    arrays, got = traj.arrays(), back.trajectory.arrays()
    assert list(got) == list(arrays)
    for name, arr in arrays.items():
        assert got[name].dtype == dtype, name
        assert got[name].shape == arr.shape, name
        assert got[name].tobytes() == np.asarray(arr, dtype=dtype).tobytes(), name  # bit-exact
    assert content_sha256(got) == traj.content_sha256() == back.to_metadata()["trajectory"]["content_sha256"]
    assert validate_asset(back).is_valid()


@pytest.mark.slow
@given(ANY_ASSET)
@settings(max_examples=50, deadline=None)
def test_generated_assets_are_valid(asset):
    report = validate_asset(asset)
    assert report.is_valid(), [(f.code, f.message) for f in report.findings]


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".skm.zarr", ".skm.zip", ".mcap"])
@given(asset=ANY_ASSET)
@SETTINGS
def test_codec_round_trip(tmp_path_factory, suffix, asset):
    path = write_asset(asset, tmp_path_factory.mktemp("codec") / f"a{suffix}")
    raw = load_raw(path)
    assert not raw.findings
    assert raw.metadata == asset.to_metadata()
    assert_same(read_asset(path, check="full"), asset)
    [report] = validate_path(path, ValidationOptions())
    assert report.is_valid(), [(f.code, f.message) for f in report.findings]


@pytest.mark.slow
@given(batch=st.lists(ANY_ASSET, min_size=1, max_size=3, unique_by=lambda a: a.id))
@SETTINGS
def test_library_round_trip(tmp_path_factory, batch):
    path = tmp_path_factory.mktemp("lib") / "a.skm-lib"
    with Library(path, mode="a") as lib:
        for asset in batch:  # one commit each: later assets append to partitions earlier ones made
            lib.add(asset)
        assert lib.add_many(batch) == 0  # the same content again is skipped, by checksum
    with Library(path) as lib:
        assert sorted(lib.entries) == sorted(a.id for a in batch)
        for asset in batch:
            assert_same(lib.get(asset.id), asset)
        for asset, back in zip(batch, lib.get_many([a.id for a in batch])):
            assert_same(back, asset)
    reports = validate_path(path, ValidationOptions())
    assert len(reports) == len(batch)
    assert all(r.is_valid() for r in reports), [(f.code, f.message) for r in reports for f in r.findings]
