"""Damaged data is refused on read with SKM107 (naming the asset and the missing chunk), by the Python API
and by every command that uses an asset's arrays; --json failures, missing inputs and LIB#ID read alike."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from cli_robust_support import build_library, call, json_document

from skillmotion_io.core.errors import ContainerError
from skillmotion_io.library.store import Library

DAMAGED = "gmt/basic_walk.pkl"


@pytest.fixture(scope="module")
def library(shared_motions, tmp_path_factory) -> Path:
    return build_library(shared_motions, tmp_path_factory.mktemp("integrity"))


@pytest.fixture
def damaged(library, tmp_path) -> tuple[Path, str, str]:
    """A copy of the library with a frame chunk that holds one asset's rows alone deleted: (library, asset id,
    chunk key)."""
    lib = tmp_path / "damaged.skm-lib"
    shutil.copytree(library, lib)
    with Library(lib) as store:
        entry = store.entry(DAMAGED)
        frames = store._frames(entry.partition)
        rows = frames.chunks[0]
        others = [store.entry(i) for i in store.ids() if i != DAMAGED and store.entry(i).partition == entry.partition]
        alone = [c for c in range(entry.offset // rows, (entry.offset + entry.length - 1) // rows + 1)
                 if not any(o.offset < (c + 1) * rows and o.offset + o.length > c * rows for o in others)]
        key = frames.metadata.encode_chunk_key((alone[0], 0))
        chunk = Path(frames.store.root) / frames.path / key
    chunk.unlink()
    return lib, DAMAGED, f"{frames.path}/{key}"


def test_the_python_api_refuses_a_missing_chunk(damaged):
    lib, asset_id, chunk = damaged
    with Library(lib) as store:
        with pytest.raises(ContainerError) as exc:
            store.get(asset_id)
        assert exc.value.code == "SKM107" and asset_id in str(exc.value) and chunk in exc.value.message
        with pytest.raises(ContainerError):
            store.get_many([asset_id])


def test_export_refuses_the_damaged_asset_and_writes_the_others(damaged, tmp_path, capsys):
    lib, asset_id, chunk = damaged
    code, out, err = call(capsys, "export", str(lib), "-f", "unitree-csv", "-o", str(tmp_path / "csv"), "--json")
    doc = json_document(out)
    assert code == 1 and [f["id"] for f in doc["failed"]] == [asset_id] and doc["failed"][0]["code"] == "SKM107"
    assert doc["exported"] and not (tmp_path / "csv" / "gmt" / "basic_walk.pkl.csv").exists()
    code, out, err = call(capsys, "export", f"{lib}#{asset_id}", "-f", "beyondmimic-npz", "-o",
                          str(tmp_path / "one.npz"))
    assert code == 1 and "SKM107" in err and chunk in err and not (tmp_path / "one.npz").exists()


def test_compose_view_and_run_refuse_the_damaged_asset(damaged, tmp_path, capsys):
    lib, asset_id, _ = damaged
    code, _, err = call(capsys, "compose", "basic walk", "-L", str(lib), "-o", str(tmp_path / "seq.skm.zip"))
    assert code == 1 and "SKM107" in err and not (tmp_path / "seq.skm.zip").exists()
    code, _, err = call(capsys, "view", f"{lib}#{asset_id}", "--rrd", str(tmp_path / "v.rrd"))
    assert code == 1 and "SKM107" in err and not (tmp_path / "v.rrd").exists()
    code, out, _ = call(capsys, "run", f"{lib}#{asset_id}", "--tracker", "kinematic", "--log", "none", "--json")
    assert code == 1 and "SKM107" in str(json_document(out))


def test_an_undamaged_library_reads_as_before(library, capsys, tmp_path):
    with Library(library) as store:
        assert len(store.get_many(store.ids())) == len(store)
    assert call(capsys, "export", str(library), "-f", "unitree-csv", "-o", str(tmp_path / "csv"))[0] == 0


def test_validate_reads_the_lib_id_form_it_prints(library, capsys):
    code, out, _ = call(capsys, "validate", f"{library}#gmt/squat.pkl", "--json")
    reports = json_document(out)
    assert code == 0 and [r["path"] for r in reports] == [f"{library}#gmt/squat.pkl"]
    code, _, err = call(capsys, "validate", f"{library}#gmt/sq")
    assert code == 1 and "SKM602" in err and "gmt/squat.pkl" in err


@pytest.mark.parametrize("command", [["info"], ["validate"], ["convert-codec", "IN", "out.skm.zip"],
                                     ["export", "IN", "-f", "unitree-csv", "-o", "o.csv"], ["view"],
                                     ["run", "IN", "--tracker", "kinematic"], ["library", "ls"],
                                     ["library", "stats"]])
def test_a_missing_input_is_the_same_everywhere(command, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [a if a != "IN" else "nope.skm.zip" for a in command]
    if "nope.skm.zip" not in argv:
        argv.append("nope.skm.zip")
    code, out, err = call(capsys, *argv, "--json")
    doc = json_document(out)
    assert code == 2 and doc["code"] == "SKM001" and doc["exit_code"] == 2 and doc["path"].endswith("nope.skm.zip")
    assert err.count("\n") == 1 and "SKM001" in err and list(tmp_path.iterdir()) == []
    code, _, err = call(capsys, *[a if a != "nope.skm.zip" else "nope.skm-lib#x" for a in argv])
    assert code == 2 and "SKM001" in err and "no such library" in err


def test_a_failure_under_json_prints_one_error_document(library, capsys):
    code, out, err = call(capsys, "info", f"{library}#nope", "--json")
    doc = json_document(out)
    assert code == 1 and doc == {"ok": False, "code": "SKM602", "message": doc["message"], "path": str(library),
                                 "field": "id", "exit_code": 1}
    code, out, _ = call(capsys, "run", "--meshes", "fine", "x", "--json")
    assert code == 2 and json_document(out)["code"] == "SKM000"
