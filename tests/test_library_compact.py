"""Removing assets and compacting a library: atomic, recorded, and safe against SIGKILL at any step."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from jsonschema import Draft202012Validator

from skillmotion_io.cli.main import main
from skillmotion_io.core.errors import LibraryError
from skillmotion_io.library.compact import compact_library, dead_rows
from skillmotion_io.library.store import Library
from skillmotion_io.motion.synthetic import generated_clip
from skillmotion_io.spec_resources import schema_registry
from skillmotion_io.validation.validator import validate_path
from skillmotion_spec import SCHEMA_DIR
from tests.library_edit import edit_index, latest_record_path

CREATED = "2026-01-01T00:00:00Z"
BLOCK_ROWS = 512  # rows per copy step: several steps per partition, so kills land inside one too
KILL = """
import os, signal, sys
from skillmotion_io.library.compact import compact_library

kill_at, seen = int(sys.argv[2]), []

def step(name):
    seen.append(name)
    print(name, flush=True)
    if len(seen) == kill_at:
        os.kill(os.getpid(), signal.SIGKILL)

compact_library(sys.argv[1], on_step=step, block_rows=int(sys.argv[3]))
"""


def _assets():
    """Three partitions (29 DoF float64, 23 DoF, 29 DoF with bodies in float32), 26 assets."""
    skills = ("wave", "squat", "walk_forward")
    out = [generated_clip(skills[i % 3], seconds=1.0 + i % 5, seed=i, created=CREATED).replace(id=f"a/{i}")
           for i in range(20)]
    out += [generated_clip("wave", seconds=2.0, seed=30 + i, profile_name="unitree_g1_23dof", created=CREATED)
            .replace(id=f"b/{i}") for i in range(3)]
    out += [generated_clip("walk_forward", seconds=1.5, seed=40 + i, with_bodies=True, dtype="float32",
                           created=CREATED).replace(id=f"c/{i}") for i in range(3)]
    return out


REMOVED = ["a/0", "a/3", "a/7", "a/8", "a/15", "b/0", "b/1", "b/2", "c/1"]  # partition b goes entirely


@pytest.fixture(scope="module")
def prepared(tmp_path_factory) -> tuple[Path, dict[str, object]]:
    """A library after 'rm': its removed rows still on disk, and the assets that remain."""
    path = tmp_path_factory.mktemp("prepared") / "lib.skm-lib"
    assets = _assets()
    with Library(path, mode="a") as lib:
        lib.add_many(assets)
        lib.add(generated_clip("squat", seconds=2.0, seed=99, created=CREATED).replace(id="a/1"), replace=True)
        assert lib.remove(REMOVED) == len(REMOVED)
    keep = {a.id: a for a in assets if a.id not in REMOVED}
    keep["a/1"] = generated_clip("squat", seconds=2.0, seed=99, created=CREATED).replace(id="a/1")
    return path, keep


def _state(path: Path, keep: dict, old: dict) -> str:
    """'old' or 'new' after checking the library opens, validates and holds exactly the assets kept."""
    lib = Library(path)
    assert set(lib.ids()) == set(keep)
    for aid, asset in keep.items():
        got = lib.get(aid)
        for name, arr in asset.trajectory.arrays().items():
            assert np.array_equal(got.trajectory.arrays()[name], arr), (aid, name)
    reports = validate_path(path)
    assert len(reports) == len(keep) and all(r.is_valid() for r in reports), [r.codes for r in reports]
    parts = {pid: (p.array_path, p.num_rows) for pid, p in lib.partitions.items()}
    if lib.generation == old["generation"]:
        assert parts == old["partitions"] and lib.removed == old["removed"]
        return "old"
    assert lib.generation == old["generation"] + 1 and not lib.removed
    assert all(n == 0 for n in dead_rows(lib).values()) and len(parts) == 2
    assert all(p != old["partitions"][pid][0] for pid, (p, _) in parts.items())
    return "new"


def _old(path: Path) -> dict:
    lib = Library(path)
    return {"generation": lib.generation, "removed": lib.removed,
            "partitions": {pid: (p.array_path, p.num_rows) for pid, p in lib.partitions.items()},
            "profiles": [p.profiles.array for p in lib.partitions.values() if p.profiles is not None]}


def test_rm_is_one_recorded_commit_and_unknown_ids_change_nothing(prepared, tmp_path):
    src, keep = prepared
    path = tmp_path / "lib.skm-lib"
    shutil.copytree(src, path)
    lib = Library(path)
    assert {r["id"] for r in lib.removed} == set(REMOVED)
    assert {r["generation"] for r in lib.removed} == {lib.generation}  # one commit removed them all
    assert all({"partition", "offset", "length"} <= set(r) for r in lib.removed)
    replaced = _assets()[1].trajectory.num_frames  # a/1's first version
    assert sum(dead_rows(lib).values()) == sum(r["length"] for r in lib.removed) + replaced
    index = latest_record_path(path).read_bytes()
    with Library(path, mode="a") as w, pytest.raises(LibraryError) as err:
        w.remove(["a/2", "no/such"], missing_ok=False)
    assert err.value.code == "SKM602" and "no/such" in err.value.message
    assert latest_record_path(path).read_bytes() == index  # nothing removed, nothing rewritten
    assert all(r.is_valid() for r in validate_path(path))


def test_compaction_frees_the_rows_and_keeps_every_asset(prepared, tmp_path):
    src, keep = prepared
    path = tmp_path / "lib.skm-lib"
    shutil.copytree(src, path)
    old = _old(path)
    result = compact_library(path, block_rows=BLOCK_ROWS)
    assert _state(path, keep, old) == "new"
    assert result.rows_freed == sum(dead_rows(Library(src)).values()) and result.bytes_after < result.bytes_before
    assert len(result.partitions_rewritten) == 2 and len(result.partitions_dropped) == 1
    assert sorted(result.arrays_removed) == sorted([p for p, _ in old["partitions"].values()] + old["profiles"])
    assert not any(p.name.startswith(".") and p.name != ".lock" for p in path.iterdir())
    schema = json.loads((SCHEMA_DIR / "library_commit.schema.json").read_text())
    for index in (latest_record_path(src), latest_record_path(path)):  # chunks before, 'array' after
        Draft202012Validator(schema, registry=schema_registry()).validate(json.loads(index.read_text()))
    again = compact_library(path)
    assert again.generation == again.generation_before and not again.partitions_rewritten
    with Library(path, mode="a") as lib:  # a compacted library takes new assets in its new arrays
        lib.add_many([generated_clip("wave", seconds=1.0, seed=7, created=CREATED).replace(id="new/0"),
                      generated_clip("wave", seconds=1.0, seed=8, profile_name="unitree_g1_23dof",
                                     created=CREATED).replace(id="new/1")])
    lib = Library(path)
    assert len(lib) == len(keep) + 2 and np.array_equal(lib.get("a/1").trajectory.joint_pos,
                                                        keep["a/1"].trajectory.joint_pos)
    assert all(r.is_valid() for r in validate_path(path))


@pytest.mark.slow
def test_sigkill_at_every_step_leaves_the_old_or_the_new_library(prepared, tmp_path):
    src, keep = prepared
    old = _old(src)
    probe = tmp_path / "probe.skm-lib"
    shutil.copytree(src, probe)
    steps: list[str] = []
    compact_library(probe, on_step=steps.append, block_rows=BLOCK_ROWS)
    assert steps[-3:] == ["synced", "committed", "cleaned"] and len(steps) >= 6
    outcomes = {}
    for k in range(1, len(steps) + 1):
        path = tmp_path / f"kill{k}.skm-lib"
        shutil.copytree(src, path)
        res = subprocess.run([sys.executable, "-c", KILL, str(path), str(k), str(BLOCK_ROWS)],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == -signal.SIGKILL, res.stderr
        assert res.stdout.split()[-1] == steps[k - 1].split()[-1]  # killed right after step k
        outcomes[steps[k - 1]] = _state(path, keep, old)
        if outcomes[steps[k - 1]] == "new" and steps[k - 1] != "cleaned":
            assert any(p.exists() for p in (path / a for a, _ in old["partitions"].values()))  # old arrays linger
        compact_library(path, block_rows=BLOCK_ROWS)  # the next compaction finishes the job and tidies up
        assert _state(path, keep, old) == "new"
        parts = Library(path).partitions
        on_disk = {f"parts/{d.parent.name}/{d.name}" for d in (path / "parts").glob("*/frames*")}
        assert on_disk == {p.array_path for p in parts.values()}
        shutil.rmtree(path)
    before = [s for s, o in outcomes.items() if o == "old"]
    assert before == steps[:steps.index("committed")], outcomes
    print(f"\nSIGKILL after each of {len(steps)} steps: {len(before)} left the old library, "
          f"{len(steps) - len(before)} the new one; never a mix")


def test_cli_rm_and_compact_json(prepared, tmp_path, capsys):
    src, keep = prepared
    path = tmp_path / "lib.skm-lib"
    shutil.copytree(src, path)
    capsys.readouterr()
    assert main(["library", "rm", str(path), "a/2", "a/4", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["removed"] == ["a/2", "a/4"] and doc["assets"] == len(keep) - 2 and doc["dead_rows"] > 0
    assert main(["library", "rm", str(path), "a/2"]) == 1  # already gone: SKM602, nothing changes
    assert "SKM602" in capsys.readouterr().err
    assert main(["library", "compact", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["rows_freed"] > 0 and doc["generation"] == doc["generation_before"] + 1
    assert len(Library(path)) == len(keep) - 2 and all(r.is_valid() for r in validate_path(path))
    assert main(["library", "compact", str(tmp_path / "missing.skm-lib")]) == 2
    assert "SKM001" in capsys.readouterr().err and not (tmp_path / "missing.skm-lib").exists()  # a missing input
    with pytest.raises(SystemExit):  # the help states the guarantee
        main(["library", "compact", "--help"])
    assert "never a mix" in capsys.readouterr().out


def test_an_array_path_outside_the_partition_is_refused(prepared, tmp_path):
    src, _ = prepared
    path = tmp_path / "lib.skm-lib"
    shutil.copytree(src, path)
    compact_library(path)
    pids = []

    def foreign(doc, rows):
        pids.append(next(iter(doc["partitions"])))
        doc["partitions"][pids[0]]["array"] = "../../elsewhere/frames"

    edit_index(path, foreign)
    pid = pids[0]
    with pytest.raises(LibraryError) as err:
        Library(path)
    assert err.value.code == "SKM601" and err.value.field == f"partitions.{pid}.array"
    assert [r.codes for r in validate_path(path)] == [["SKM601"]]


def test_a_reader_open_across_a_compaction_keeps_reading_its_rows(prepared, tmp_path):
    """Superseded arrays outlive the readers that may use them; the next compaction deletes them."""
    src, keep = prepared
    path = tmp_path / "lib.skm-lib"
    shutil.copytree(src, path)
    old = _old(path)
    reader = Library(path)
    first = reader.get("a/2")  # its arrays are open (and cached) now
    result = compact_library(path)
    assert result.generation == result.generation_before + 1 and result.arrays_kept and not result.arrays_removed
    assert all((path / a).is_dir() for a in result.arrays_kept)
    for aid in ("a/2", "a/19", "c/2"):  # the reader's index still names the old arrays, and they are there
        got = reader.get(aid)
        assert np.array_equal(got.trajectory.joint_pos, keep[aid].trajectory.joint_pos), aid
    assert np.array_equal(first.trajectory.root_pos, keep["a/2"].trajectory.root_pos)
    assert _state(path, keep, old) == "new"
    reader.close()
    again = compact_library(path)
    assert sorted(again.arrays_removed) == result.arrays_kept and not again.arrays_kept
    assert again.generation == result.generation  # nothing rewritten, only the leftovers deleted
