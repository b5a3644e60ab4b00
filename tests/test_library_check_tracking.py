"""``skillmotion library check-tracking``: more trackers' evidence for the assets a library holds, on real clips."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from skillmotion_io.cli.main import main
from skillmotion_io.library.boundary_profiles import read_profiles
from skillmotion_io.library.store import Library
from skillmotion_io.validation.validator import validate_path

CLIPS = {"walk": ["gmt/motions/walk_stand.pkl"], "kick": ["gmt/motions/airkick_stand.pkl"]}
WALK, KICK = "gmt/walk_stand.pkl", "gmt/airkick_stand.pkl"


@pytest.fixture(scope="module")
def ungated(labelled_library, tmp_path_factory) -> Path:
    """Two real clips through the gate with no tracker, and the standing asset."""
    return labelled_library(tmp_path_factory.mktemp("ct") / "lib.skm-lib", CLIPS)


def _copy(src: Path, tmp_path: Path) -> Path:
    dest = tmp_path / "lib.skm-lib"
    shutil.copytree(src, dest)
    return dest


def _run(capsys, *argv: str) -> tuple[int, dict]:
    code = main(["library", "check-tracking", *argv, "--workers", "1", "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)  # exactly one JSON document on stdout


def _tracking(lib: Library, aid: str) -> list[tuple[str, str]]:
    return [(e.measured["tracker"], e.result) for e in lib.get(aid).execution.admission.evidence
            if e.check == "physical_trackability"]


def _digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_adds_one_entry_per_asset_keeps_profiles_valid_and_a_rerun_skips(ungated, tmp_path, capsys):
    path = _copy(ungated, tmp_path)
    code, doc = _run(capsys, str(path), "--trackers", "holosoma-loco")
    assert code == 0
    loco = doc["counts"]["holosoma-loco"]
    assert loco["checked"] == 2 and loco["passed"] + loco["warned"] + loco["failed"] == 2
    assert loco["skipped"] == 1 and doc["not_checked"]["standing"] == 1 and doc["assets"] == 3
    assert doc["generation"] == doc["generation_before"] + 1 and doc["out"] is None
    with Library(path) as lib:
        for aid in (WALK, KICK):
            assert [t for t, _ in _tracking(lib, aid)] == ["holosoma-loco"]
            assert lib.get(aid).boundary.exit.feasibility is not None  # none was recorded: the new one is
        assert _tracking(lib, "skillmotion/stand") == []
        assert not read_profiles(lib, lib.ids()).unusable  # only metadata changed: the profiles still hold
    assert all(r.is_valid() for r in validate_path(path))
    before = _digest(path)
    code, doc = _run(capsys, str(path), "--trackers", "holosoma-loco")
    assert code == 0 and doc["counts"]["holosoma-loco"] == {"checked": 0, "passed": 0, "warned": 0, "failed": 0,
                                                            "skipped": 3}
    assert doc["generation"] == doc["generation_before"] and _digest(path) == before  # nothing to do: untouched


def test_out_writes_a_new_library_and_leaves_the_source_byte_identical(ungated, tmp_path, capsys):
    src = _copy(ungated, tmp_path)
    before = _digest(src)
    out = tmp_path / "new.skm-lib"
    code, doc = _run(capsys, str(src), "--trackers", "holosoma-loco", "--ids", "gmt/walk*", "--out", str(out))
    assert code == 0 and doc["out"] == str(out) and doc["assets"] == 1
    assert doc["counts"]["holosoma-loco"]["checked"] == 1
    assert _digest(src) == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left beside it
    with Library(out) as lib, Library(src) as old:
        assert lib.ids() == old.ids()
        assert [t for t, _ in _tracking(lib, WALK)] == ["holosoma-loco"] and _tracking(lib, KICK) == []
        assert lib.get(KICK).to_metadata() == old.get(KICK).to_metadata()
        assert not read_profiles(lib, lib.ids()).unusable
    assert all(r.is_valid() for r in validate_path(out))
    code = main(["library", "check-tracking", str(src), "--trackers", "holosoma-loco", "--out", str(out)])
    assert code == 1 and "SKM601" in capsys.readouterr().err  # never written over


def test_an_asset_one_tracker_failed_is_admitted_when_another_passes_it(ungated, tmp_path):
    from skillmotion_io.ingest.admission import admit
    from skillmotion_io.library.check_tracking import check_library_tracking
    from skillmotion_runner.trackability import ExitCheckConfig, ExitTrackabilityCheck

    path = _copy(ungated, tmp_path)
    pd = ExitTrackabilityCheck(ExitCheckConfig(tracker="pd"))  # falls about a second into a 7 s clip
    with Library(path, mode="a") as lib:
        gated = admit(lib.get(WALK), trackability=pd, motion=True)
        assert gated.status == "quarantined" and gated.boundary.exit.feasibility is None
        lib.add(gated, replace=True)
    result = check_library_tracking(path, "holosoma-loco", ids=WALK, workers=1)
    assert result.counts["holosoma-loco"].passed == 1
    assert result.changed == [{"id": WALK, "before": "quarantined", "after": "admitted"}]
    assert result.exit_feasibility_recorded == 1
    with Library(path) as lib:
        asset = lib.get(WALK)
        assert _tracking(lib, WALK) == [("pd", "fail"), ("holosoma-loco", "pass")]
        assert asset.status == "admitted" and not asset.execution.admission.reasons
        assert asset.boundary.exit.feasibility is not None and asset.boundary.exit.feasibility.tracker == "holosoma-loco"


@pytest.mark.slow
def test_twist2_evidence_and_its_exit_feasibility_are_kept(shared_motions, twist2_policy, tmp_path, capsys):
    path = tmp_path / "lib.skm-lib"
    clip = str(shared_motions / CLIPS["walk"][0])
    assert main(["convert", clip, "-o", str(path), "--check-tracking", "twist2", "--workers", "1", "--json"]) == 0
    capsys.readouterr()
    with Library(path) as lib:
        feasibility = lib.get(WALK).boundary.exit.feasibility
    code, doc = _run(capsys, str(path), "--trackers", "twist2,holosoma-loco")
    assert code == 0 and doc["counts"]["twist2"]["checked"] == 0 and doc["counts"]["twist2"]["skipped"] == 1
    assert doc["counts"]["holosoma-loco"]["checked"] == 1
    with Library(path) as lib:
        assert [t for t, _ in _tracking(lib, WALK)] == ["twist2", "holosoma-loco"]
        assert lib.get(WALK).boundary.exit.feasibility == feasibility


def test_bad_input_is_one_line_with_its_code(ungated, tmp_path, capsys):
    path = _copy(ungated, tmp_path)
    before = _digest(path)
    assert main(["library", "check-tracking", str(path), "--trackers", "holosoma-loco,gmt"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "SKM000" in err and "'gmt'" in err
    assert main(["library", "check-tracking", str(tmp_path / "missing"), "--trackers", "holosoma-loco"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "SKM001" in err and not (tmp_path / "missing").exists()  # a missing input
    assert main(["library", "check-tracking", str(path), "--trackers", "holosoma-loco", "--ids", "nope/*"]) == 1
    assert "SKM602" in capsys.readouterr().err
    assert _digest(path) == before
    with pytest.raises(SystemExit) as exc:
        main(["library", "check-tracking", "--help"])
    assert exc.value.code == 0 and "quarantined only when" in capsys.readouterr().out
