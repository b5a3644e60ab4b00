"""The output policy on real files: nothing existing is replaced without --force, no output lands inside a
library or an input, an unusable input creates nothing, an unwritable place is refused up front."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_robust_support import build_library, call, digest, json_document

from skillmotion_io.cli import outputs
from skillmotion_io.core.errors import UsageError
from skillmotion_io.library.store import Library


@pytest.fixture(scope="module")
def library(shared_motions, tmp_path_factory) -> Path:
    return build_library(shared_motions, tmp_path_factory.mktemp("outputs"))


@pytest.fixture
def asset_file(library, tmp_path, capsys) -> Path:
    out = tmp_path / "squat.skm.zip"
    assert call(capsys, "convert-codec", f"{library}#gmt/squat.pkl", str(out))[0] == 0
    return out


def test_convert_report_into_the_library_index_is_refused(library, shared_motions, capsys):
    before = digest(library)
    code, _, err = call(capsys, "convert", str(shared_motions / "gmt/motions/squat.pkl"), "-o", str(library),
                        "--report", str(library / "index.json"))
    assert code == 2 and "SKM003" in err and "inside the library" in err and err.count("\n") == 1
    assert digest(library) == before


def test_convert_report_that_is_a_folder_or_a_foreign_file(shared_motions, tmp_path, capsys):
    src = str(shared_motions / "gmt/motions/squat.pkl")
    (tmp_path / "dir").mkdir()
    code, _, err = call(capsys, "convert", src, "-o", str(tmp_path / "a.skm-lib"), "--report", str(tmp_path / "dir"))
    assert code == 2 and "SKM003" in err and "folder" in err
    notes = tmp_path / "notes.json"
    notes.write_text('{"mine": true}')
    code, _, err = call(capsys, "convert", src, "-o", str(tmp_path / "a.skm-lib"), "--report", str(notes))
    assert code == 2 and "SKM002" in err and notes.read_text() == '{"mine": true}'
    assert not (tmp_path / "a.skm-lib").exists()  # refused before any work
    report = tmp_path / "report.json"
    assert call(capsys, "convert", src, "-o", str(tmp_path / "a.skm-lib"), "--report", str(report))[0] == 0
    assert call(capsys, "convert", src, "-o", str(tmp_path / "a.skm-lib"), "--report", str(report))[0] == 0  # rerun


@pytest.mark.parametrize("sources", [["nope.pkl"], ["empty"], ["nothing*.pkl"]])
def test_convert_of_nothing_usable_creates_no_library(sources, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty").mkdir()
    code, out, err = call(capsys, "convert", *sources, "-o", "out.skm-lib", "--json")
    assert code == 2 and "SKM001" in err and not (tmp_path / "out.skm-lib").exists()
    assert json_document(out)["code"] == "SKM001"


def test_convert_of_files_of_no_known_format_fails_and_leaves_nothing(tmp_path, capsys):
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "README").write_text("hello")
    code, out, err = call(capsys, "convert", str(tmp_path / "src"), "-o", str(tmp_path / "out.skm-lib"))
    assert code == 1 and "nothing converted" in err and not (tmp_path / "out.skm-lib").exists()
    assert "0 converted" in out and "1 skipped" in out


def test_convert_counts_each_file_once_with_plural_words(shared_motions, tmp_path, capsys):
    src = str(shared_motions / "gmt/motions/squat.pkl")
    code, out, _ = call(capsys, "convert", src, src, "-o", str(tmp_path / "a.skm-lib"))
    assert code == 0 and "read 1 file " in out and "1 new asset " in out
    assert len(Library(tmp_path / "a.skm-lib")) == 1


def test_compose_keeps_an_existing_folder_and_file_without_force(library, tmp_path, capsys):
    folder = tmp_path / "mine.skm.zarr"
    (folder / "sub").mkdir(parents=True)
    (folder / "keep.txt").write_text("keep")
    (folder / "sub" / "thesis.txt").write_text("thesis")
    code, _, err = call(capsys, "compose", "squat", "-L", str(library), "-o", str(folder))
    assert code == 2 and "SKM002" in err and (folder / "sub" / "thesis.txt").read_text() == "thesis"
    zipped = tmp_path / "seq.skm.zip"
    zipped.write_bytes(b"user data")
    code, _, err = call(capsys, "compose", "squat", "-L", str(library), "-o", str(zipped))
    assert code == 2 and "SKM002" in err and zipped.read_bytes() == b"user data"
    assert call(capsys, "compose", "squat", "-L", str(library), "-o", str(zipped), "--force")[0] == 0
    assert zipped.read_bytes() != b"user data"


def test_compose_into_a_folder_named_like_a_file_or_inside_the_library(library, tmp_path, capsys):
    (tmp_path / "dir.mcap").mkdir()
    before = digest(library)
    code, _, err = call(capsys, "compose", "squat", "-L", str(library), "-o", str(tmp_path / "dir.mcap"))
    assert code == 2 and "SKM003" in err and "folder" in err
    code, _, err = call(capsys, "compose", "squat", "-L", str(library), "-o", str(library / "x.skm.zip"))
    assert code == 2 and "SKM003" in err and digest(library) == before


def test_compose_refuses_an_instruction_with_a_plan_and_an_unknown_tracker(library, capsys):
    code, _, err = call(capsys, "compose", "squat", "--plan", "walk", "-L", str(library))
    assert code == 2 and "not both" in err
    code, _, err = call(capsys, "compose", "squat", "-L", str(library), "--tracker", "bogus")
    assert code == 2 and "unknown tracker 'bogus'" in err


def test_export_keeps_existing_csv_and_sidecar(library, tmp_path, capsys):
    notes = tmp_path / "notes.json"
    notes.write_text("my notes")
    code, _, err = call(capsys, "export", f"{library}#gmt/squat.pkl", "-f", "unitree-csv", "-o",
                        str(tmp_path / "notes.csv"))
    assert code == 2 and "SKM002" in err and notes.read_text() == "my notes"
    assert not (tmp_path / "notes.csv").exists()
    out = tmp_path / "squat.csv"
    assert call(capsys, "export", f"{library}#gmt/squat.pkl", "-f", "unitree-csv", "-o", str(out))[0] == 0
    code, _, err = call(capsys, "export", f"{library}#gmt/squat.pkl", "-f", "unitree-csv", "-o", str(out))
    assert code == 2 and "SKM002" in err
    assert call(capsys, "export", f"{library}#gmt/squat.pkl", "-f", "unitree-csv", "-o", str(out), "--force")[0] == 0


def test_export_of_a_library_into_a_file_name_itself_or_with_select_alone(library, asset_file, tmp_path, capsys):
    before = digest(library)
    code, _, err = call(capsys, "export", str(library), "-f", "unitree-csv", "-o", str(tmp_path / "all.csv"))
    assert code == 2 and "name a folder" in err and not (tmp_path / "all.csv").exists()
    code, _, err = call(capsys, "export", str(library), "-f", "unitree-csv", "-o", str(library))
    assert code == 2 and "SKM003" in err and digest(library) == before
    code, _, err = call(capsys, "export", str(asset_file), "-f", "unitree-csv", "-o", str(tmp_path / "a.csv"),
                        "--select", "gmt/*")
    assert code == 2 and "--select" in err


def test_export_one_unreadable_file_among_several_fails_alone(asset_file, tmp_path, capsys):
    bad = tmp_path / "bad.skm.zip"
    bad.write_bytes(b"PK\x03\x04 truncated")
    code, out, err = call(capsys, "export", str(asset_file), str(bad), "-f", "unitree-csv", "-o",
                          str(tmp_path / "out"), "--json")
    doc = json_document(out)
    assert code == 1 and len(doc["exported"]) == 1 and doc["failed"][0]["id"] == str(bad)


def test_convert_codec_refuses_its_input_and_a_library_folder(library, asset_file, capsys):
    before = digest(asset_file)
    code, _, err = call(capsys, "convert-codec", str(asset_file), str(asset_file), "--force")
    assert code == 2 and "SKM003" in err and digest(asset_file) == before
    code, _, err = call(capsys, "convert-codec", str(asset_file), str(library / "parts" / "x.mcap"))
    assert code == 2 and "inside the library" in err


def test_run_and_view_refuse_logs_inside_a_library(library, asset_file, capsys):
    code, _, err = call(capsys, "run", str(asset_file), "--rrd", str(library / "a.rrd"), "--tracker", "kinematic")
    assert code == 2 and "SKM003" in err
    code, _, err = call(capsys, "view", str(asset_file), "--rrd", str(library / "a.rrd"))
    assert code == 2 and "SKM003" in err


def test_demo_refuses_a_file_as_out_and_a_motions_folder_without_clips(tmp_path, capsys):
    (tmp_path / "afile.txt").write_text("x")
    code, _, err = call(capsys, "demo", "--out", str(tmp_path / "afile.txt"))
    assert code == 2 and "SKM003" in err and (tmp_path / "afile.txt").read_text() == "x"
    code, _, err = call(capsys, "demo", "--motions", str(tmp_path / "nope"))
    assert code == 2 and "SKM001" in err
    code, _, err = call(capsys, "demo", "--motions", str(tmp_path))
    assert code == 2 and "none of the demo clips" in err


def test_unwritable_places_are_refused_with_a_code(tmp_path, monkeypatch):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(UsageError) as exc:
        outputs.check_output(tmp_path / "afile" / "out.csv")
    assert exc.value.code == "SKM003" and "is a file" in exc.value.message
    ro = tmp_path / "ro"
    ro.mkdir()
    real_access = outputs.os.access
    monkeypatch.setattr(outputs.os, "access", lambda p, mode: False if Path(p) == ro else real_access(p, mode))
    with pytest.raises(UsageError) as exc:  # the check a non-root user gets for a read-only folder
        outputs.check_output(ro / "out.skm.zip")
    assert exc.value.code == "SKM003" and "permission denied" in exc.value.message


def test_mujoco_warnings_leave_no_log_in_the_working_directory(tmp_path, monkeypatch):
    import mujoco

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(outputs, "MUJOCO_LOG", tmp_path.parent / f"{tmp_path.name}-mujoco.log")
    outputs.redirect_mujoco_log()
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='.1'/></body>"
                                           "</worldbody></mujoco>")
    data = mujoco.MjData(model)
    data.qvel[:] = 1e30
    mujoco.mj_step(model, data)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert "unstable" in outputs.MUJOCO_LOG.read_text()


def test_report_json_is_the_one_document(library, tmp_path, capsys, shared_motions):
    code, out, _ = call(capsys, "convert", str(shared_motions / "gmt/motions/squat.pkl"), "-o",
                        str(tmp_path / "b.skm-lib"), "--json")
    assert code == 0 and json.loads(out)["files"] == 1


def test_convert_fps_that_contradicts_a_stored_rate_fails_the_file(shared_motions, tmp_path, capsys):
    code, out, _ = call(capsys, "convert", str(shared_motions / "gmt/motions/squat.pkl"), "-o",
                        str(tmp_path / "a.skm-lib"), "--fps", "1000")
    assert code == 1 and "stores 60 Hz and --fps says 1000" in out and not (tmp_path / "a.skm-lib").exists()


def test_check_tracking_out_inside_the_library_is_refused(library, capsys):
    before = digest(library)
    code, _, err = call(capsys, "library", "check-tracking", str(library), "--trackers", "pd", "--out",
                        str(library / "sub.skm-lib"))
    assert code == 2 and "inside the library" in err and digest(library) == before


def test_run_log_names_carry_their_format(asset_file, tmp_path, capsys):
    code, _, err = call(capsys, "run", str(asset_file), "--tracker", "kinematic", "--rrd", str(tmp_path / "o.mcap"))
    assert code == 2 and "end it with .rrd" in err and not (tmp_path / "o.mcap").exists()
