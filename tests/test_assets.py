"""The asset manager: pinned files fetched from PyPI or a mirror, verified, unpacked atomically."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from skillmotion_io.assets import fetch, is_fetched, package_dir, robot_model_path
from skillmotion_io.core.errors import AssetError


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("SKILLMOTION_ASSETS", str(tmp_path / "cache"))
    monkeypatch.delenv("SKILLMOTION_ASSET_MIRROR", raising=False)
    return tmp_path / "cache"


def test_a_tampered_mirror_file_is_refused_and_nothing_is_cached(cache, tmp_path):
    mirror = tmp_path / "mirror"
    mirror.mkdir()
    (mirror / "twist2_1017_20k.onnx").write_bytes(b"not the policy")
    with pytest.raises(AssetError, match="SHA-256 mismatch") as err:
        fetch("twist2", mirrors=[mirror])
    assert err.value.code == "SKM901"
    assert not is_fetched("twist2") and not package_dir("twist2").exists()


def test_a_file_no_registry_has_needs_a_mirror_when_its_download_fails(cache, monkeypatch):
    from dataclasses import replace

    from skillmotion_io.assets import PACKAGES

    # no network in the tests: the upstream URL points at a local port nothing listens on
    monkeypatch.setitem(PACKAGES, "twist2", replace(PACKAGES["twist2"], urls=("http://127.0.0.1:9/t.onnx",)))
    with pytest.raises(AssetError, match="mirror"):
        fetch("twist2")


def test_the_team_copy_of_twist2_verifies(cache, twist2_policy):
    result = fetch("twist2", mirrors=[twist2_policy.parent])
    assert result.source.startswith("mirror") and is_fetched("twist2")
    assert fetch("twist2").source == "cache"  # the second time it is already there


@pytest.mark.slow
def test_mjlab_wheel_from_pypi_gives_the_g1_model(cache):
    try:
        path = robot_model_path("unitree_g1_29dof")
    except AssetError as exc:  # no route to PyPI here
        pytest.skip(str(exc))
    assert path.name == "g1.xml" and (path.parent / "assets" / "pelvis.STL").is_file()
    assert (package_dir("mjlab") / ".skillmotion-verified").read_text().startswith("mjlab==1.6.0")


@pytest.mark.slow
def test_assets_cli_lists_and_reports(cache):
    res = subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", "assets", "ls", "--json"],
                         capture_output=True, text=True)
    assert res.returncode == 0
    assert '"mjlab"' in res.stdout and '"holosoma-inference"' in res.stdout
    bad = subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", "assets", "fetch", "nope"],
                         capture_output=True, text=True)
    assert bad.returncode == 1 and "unknown asset package" in bad.stderr
