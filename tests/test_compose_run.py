"""A reference composed into a library is admitted there, and ``skillmotion run LIB`` runs it.

Through the real CLI entry, in process, on converted real clips: convert, add the standing
asset, compose into the library (and into a second one), run the library.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from skillmotion_io.cli.main import main
from skillmotion_io.library.store import Library

CLIPS = ("gmt/motions/walk_stand.pkl", "gmt/motions/squat.pkl")
COMPOSED = "composed/choreo/walk+squat"


@pytest.fixture(scope="module")
def library(shared_motions, tmp_path_factory) -> Path:
    lib = tmp_path_factory.mktemp("composelib") / "lib.skm-lib"
    assert main(["convert", *(str(shared_motions / c) for c in CLIPS), "-o", str(lib)]) == 0
    assert main(["library", "add-standing", str(lib)]) == 0
    return lib


def _run_json(capsys, *argv: str) -> tuple[int, list[dict]]:
    capsys.readouterr()
    code = main(["run", *argv, "--tracker", "kinematic", "--log", "none", "--workers", "1", "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out) if code == 0 else []


def test_composed_into_the_library_it_is_admitted_and_runs(library, capsys, tmp_path):
    assert main(["compose", "walk, then squat", "-L", str(library), "-o", str(library)]) == 0
    assert "admitted" in capsys.readouterr().out
    with Library(library) as lib:
        asset = lib.get(COMPOSED)
    assert asset.status == "admitted"
    checks = {e.check: e.result for e in asset.execution.admission.evidence}
    assert checks["format_validation"] in ("pass", "warn") and checks["composition"] == "pass"

    code, records = _run_json(capsys, str(library), "--select", "composed/*", "--log-dir", str(tmp_path))
    assert code == 0
    assert [r["asset"] for r in records] == [COMPOSED]
    assert records[0]["success"] and not records[0].get("error")

    # a whole-library run includes it next to the clips it was made of
    code, records = _run_json(capsys, str(library), "--log-dir", str(tmp_path))
    assert code == 0 and COMPOSED in {r["asset"] for r in records}


def test_composed_into_another_library(library, capsys, tmp_path):
    out = tmp_path / "lib2.skm-lib"
    assert main(["compose", "--plan", "squat,walk", "-L", str(library), "-o", str(out)]) == 0
    code, records = _run_json(capsys, str(out), "--log-dir", str(tmp_path))
    assert code == 0
    assert [r["asset"] for r in records] == ["composed/choreo/squat+walk"] and records[0]["success"]


def test_a_library_of_pending_assets_says_what_to_do(library, capsys, tmp_path):
    from skillmotion_io.io import read_asset

    zipped = tmp_path / "seq.skm.zip"  # written to a file, the composed asset is not admitted
    assert main(["compose", "walk, then squat", "-L", str(library), "-o", str(zipped)]) == 0
    pending = read_asset(zipped)
    assert pending.status == "pending"
    lib2 = tmp_path / "pending.skm-lib"
    with Library(lib2, mode="a") as lib:
        lib.add(pending)
    capsys.readouterr()
    assert main(["run", str(lib2), "--tracker", "kinematic", "--log", "none"]) == 2
    err = capsys.readouterr().err
    assert "1 pending" in err and COMPOSED in err and f"skillmotion run '{COMPOSED}' --library" in err
    # named by id it runs anyway
    assert main(["run", COMPOSED, "--library", str(lib2), "--tracker", "kinematic", "--log", "none"]) == 0
