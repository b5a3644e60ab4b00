"""One clip, one asset: a second file of a clip becomes a provenance entry of the asset, not an asset."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from skillmotion_io.cli.main import main
from skillmotion_io.ingest.convert_job import SourceFile, convert_file
from skillmotion_io.ingest.fingerprint import JOINT_TOL_RAD, Deduplicator, compare, fingerprint, may_match
from skillmotion_io.library.store import Library
from skillmotion_io.model import Provenance
from skillmotion_io.validation.validator import validate_asset

pytestmark = pytest.mark.shared

PAIR = "g1_moves/bonus/B_Fence2/{}/B_Fence2.{}"


def _convert(path: Path, dataset: str = "g1_moves"):
    result = convert_file(SourceFile(path=path, dataset=dataset, explicit=True))
    assert result.assets, result.error
    return result.assets[0]


@pytest.fixture(scope="module")
def pair(shared_motions):
    return (_convert(shared_motions / PAIR.format("retarget", "csv")),
            _convert(shared_motions / PAIR.format("training", "npz")))


@pytest.mark.slow
def test_converting_g1_moves_gives_one_asset_per_clip(shared_motions, tmp_path, capsys):
    root = shared_motions / "g1_moves"
    files = sorted(p for p in root.rglob("*") if p.suffix in (".csv", ".npz"))
    clips = {p.stem for p in files}
    lib = tmp_path / "g1.skm-lib"
    capsys.readouterr()
    assert main(["convert", str(root), "-o", str(lib), "--workers", "2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["assets"] == len(files) and len(report["duplicates_merged"]) == len(files) - len(clips) == 12
    with Library(lib) as store:
        assert len(store) == len(clips) == 45
        by_stem = {Path(e.metadata["semantic"]["provenance"]["original_file"]).stem: e for e in store.entries.values()}
        assert set(by_stem) == clips
        for npz in (p for p in files if p.suffix == ".npz"):
            prov = by_stem[npz.stem].metadata["semantic"]["provenance"]
            assert prov["original_file"] == f"{npz.stem}.csv"  # the smaller id of the two is kept
            [extra] = prov["also_from"]
            assert extra["original_file"] == npz.name and extra["converter"] == "beyondmimic-npz"
            assert extra["max_joint_diff_rad"] < 1e-4 and extra["max_root_diff_m"] < 2e-4
            assert extra["source_fps"] == 60.0 and len(extra["original_sha256"]) == 64
    capsys.readouterr()
    assert main(["library", "stats", str(lib), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["duplicates_merged"] == 12
    # a rerun finds every file, the merged ones included, already converted
    assert main(["convert", str(root), "-o", str(lib), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["files_unchanged"] == len(files) and again["assets"] == 0


def test_the_kept_asset_does_not_depend_on_which_file_finished_first(pair, tmp_path):
    csv, npz = pair
    for order in ([[npz], [csv]], [[csv], [npz]], [[npz, csv]]):
        lib_path = tmp_path / f"lib{len(list(tmp_path.iterdir()))}.skm-lib"
        with Library(lib_path, mode="a") as lib:
            dedup = Deduplicator(lib)
            for batch in order:
                dedup.add(batch)
            assert lib.ids() == [csv.id]
            kept = lib.get(csv.id)
        assert [r["asset_id"] for r in kept.semantic.provenance.also_from] == [npz.id]
        assert len(dedup.merges) == 1 and dedup.merges[0]["id"] == csv.id
        assert validate_asset(kept).is_valid(strict=True), validate_asset(kept).codes


def test_an_asset_from_an_earlier_job_keeps_its_id(pair, tmp_path):
    csv, npz = pair
    with Library(tmp_path / "lib.skm-lib", mode="a") as lib:
        Deduplicator(lib).add([npz])
        Deduplicator(lib).add([csv])  # another job: the existing asset stays and records the new file
        assert lib.ids() == [npz.id]
        assert lib.get(npz.id).semantic.provenance.also_from[0]["original_file"] == "B_Fence2.csv"


def test_the_fingerprint_decides_not_the_file_name(pair, shared_motions, tmp_path):
    csv, _ = pair
    src = shared_motions / PAIR.format("retarget", "csv")
    renamed = tmp_path / "data" / "completely_other_name.csv"
    renamed.parent.mkdir()
    shutil.copy(src, renamed)
    renamed.with_suffix(".json").write_text('{"fps": 60}')
    copy = _convert(renamed, dataset="data")
    match = compare(csv.trajectory, copy.trajectory)
    assert match is not None and match.max_joint_diff_rad == 0.0
    # the same name with another motion is not a duplicate: one joint off by twice the tolerance
    data = np.loadtxt(src, delimiter=",")
    data[:, 7 + 3] += 2 * JOINT_TOL_RAD
    other = tmp_path / "same" / "B_Fence2.csv"
    other.parent.mkdir()
    np.savetxt(other, data, delimiter=",", fmt="%.6f")
    other.with_suffix(".json").write_text('{"fps": 60}')
    moved = _convert(other)
    assert not may_match(fingerprint(csv.trajectory), fingerprint(moved.trajectory))
    assert compare(csv.trajectory, moved.trajectory) is None
    with Library(tmp_path / "lib.skm-lib", mode="a") as lib:
        dedup = Deduplicator(lib)
        dedup.add([csv, copy.replace(id="data/completely_other_name.csv")])
        dedup.add([moved.replace(id="same/B_Fence2.csv")])
        # the renamed copy merged (the smaller id, data/..., is kept); the altered clip did not
        assert sorted(lib.ids()) == ["data/completely_other_name.csv", "same/B_Fence2.csv"]
        assert lib.get("data/completely_other_name.csv").semantic.provenance.also_from[0]["asset_id"] == csv.id


def test_keep_duplicates_keeps_every_file(shared_motions, tmp_path, capsys):
    lib = tmp_path / "lib.skm-lib"
    files = [str(shared_motions / PAIR.format("retarget", "csv")), str(shared_motions / PAIR.format("training", "npz"))]
    assert main(["convert", *files, "-o", str(lib), "--keep-duplicates", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["duplicates_merged"] == []
    with Library(lib) as store:
        assert len(store) == 2


def test_also_from_round_trips_through_the_model_and_the_schema(pair):
    csv, npz = pair
    record = {"original_file": "x.npz", "converter": "beyondmimic-npz", "converter_version": "0.1.0",
              "original_sha256": "0" * 64, "max_joint_diff_rad": 1e-5}
    prov = Provenance.from_dict({**csv.semantic.provenance.to_dict(), "also_from": [record]})
    assert prov.also_from == (record,) and prov.to_dict()["also_from"] == [record]
    from dataclasses import replace

    asset = csv.replace(semantic=replace(csv.semantic, provenance=prov))
    assert validate_asset(asset).is_valid(strict=True), validate_asset(asset).codes
    bad = csv.replace(semantic=replace(csv.semantic, provenance=replace(prov, also_from=({"original_file": "x"},))))
    assert "SKM201" in validate_asset(bad).codes  # converter and converter_version are required
