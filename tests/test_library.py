"""The library store: scale layout, idempotent writes, crash safety, queries."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skillmotion_io.core.errors import LibraryError
from skillmotion_io.library import store
from skillmotion_io.library.store import Library
from skillmotion_io.motion.synthetic import generated_clip
from skillmotion_io.validation.validator import validate_path


def _assets(n: int, prefix: str = "a"):
    skills = ("wave", "squat", "walk_forward")
    return [generated_clip(skills[i % 3], seconds=1.0 + i % 4, seed=i, created="2026-01-01T00:00:00Z")
            .replace(id=f"{prefix}/{i}") for i in range(n)]


def test_add_reopen_get_identical(tmp_path):
    assets = _assets(30)
    with Library(tmp_path / "lib.skm-lib", mode="a") as lib:
        assert lib.add_many(assets) == 30
    lib = Library(tmp_path / "lib.skm-lib")
    assert len(lib) == 30 and lib.ids() == [a.id for a in assets]
    for a in assets[::7]:
        b = lib.get(a.id)
        assert b.to_metadata() == a.to_metadata()
        for name, arr in a.trajectory.arrays().items():
            assert np.array_equal(b.trajectory.arrays()[name], arr)
    assert len(lib.partitions) == 1


def test_rerun_is_idempotent_and_conflicts_are_errors(tmp_path):
    path = tmp_path / "lib.skm-lib"
    assets = _assets(5)
    with Library(path, mode="a") as lib:
        lib.add_many(assets)
        gen = lib.generation
        assert lib.add_many(assets) == 0  # same ids, same content: nothing to do
        assert lib.generation == gen
        changed = generated_clip("squat", seconds=2.0, seed=99).replace(id=assets[0].id)
        with pytest.raises(LibraryError):
            lib.add(changed)
        lib.add(changed, replace=True)
        assert len(lib) == 5
        assert np.array_equal(lib.get(assets[0].id).trajectory.joint_pos, changed.trajectory.joint_pos)
        with pytest.raises(LibraryError):
            lib.add_many([assets[1], assets[1]], replace=True)


def test_crash_before_index_commit_keeps_the_library(tmp_path, monkeypatch):
    path = tmp_path / "lib.skm-lib"
    first, second = _assets(4, "first"), _assets(6, "second")
    with Library(path, mode="a") as lib:
        lib.add_many(first)

    def crash(self, generation, **record):
        raise OSError("killed before the commit record was written")

    monkeypatch.setattr(store.Library, "_write_record", crash)
    with Library(path, mode="a") as lib, pytest.raises(OSError):
        lib.add_many(second)  # rows were written; the commit point was not reached
    monkeypatch.undo()
    lib = Library(path)
    assert lib.ids() == [a.id for a in first]
    assert all(r.is_valid() for r in validate_path(path))
    with Library(path, mode="a") as lib:  # a rerun finishes the job over the stray rows
        assert lib.add_many(second) == 6
    lib = Library(path)
    assert len(lib) == 10
    assert all(r.is_valid() for r in validate_path(path))
    assert np.array_equal(lib.get(second[5].id).trajectory.joint_pos, second[5].trajectory.joint_pos)


def test_query_and_remove(tmp_path):
    path = tmp_path / "lib.skm-lib"
    with Library(path, mode="a") as lib:
        lib.add_many(_assets(9))
        assert len(lib.query(label="walk forward")) == 3
        assert len(lib.query(label="WALK_FORWARD")) == 3  # alias, case-insensitive
        assert len(lib.query(status="admitted")) == 0
        assert lib.remove(["a/0", "a/1", "nope"]) == 2
    lib = Library(path)
    assert "a/0" not in lib and len(lib) == 7
    with pytest.raises(LibraryError) as err:
        lib.get("a/0")
    assert err.value.code == "SKM602"


def test_partitions_separate_embodiments(tmp_path):
    a = generated_clip("wave", seconds=1.0, seed=1)
    b = generated_clip("wave", seconds=1.0, seed=2, profile_name="unitree_g1_23dof").replace(id="g/23")
    c = generated_clip("walk_forward", seconds=1.0, seed=3, with_bodies=True, dtype="float32").replace(id="g/b")
    with Library(tmp_path / "l.skm-lib", mode="a") as lib:
        lib.add_many([a, b, c])
        assert len(lib.partitions) == 3
    lib = Library(tmp_path / "l.skm-lib")
    assert lib.get("g/23").trajectory.num_joints == 23
    assert lib.get("g/b").trajectory.body_pos.dtype == np.float32
    assert lib.get("g/b").trajectory.body_pos.shape[1:] == (3, 3)


def test_damaged_index_is_a_coded_error(tmp_path):
    """A commit record of the wrong shape or a damaged index chunk: SKM601 naming it, never a traceback."""
    path = tmp_path / "l.skm-lib"
    with Library(path, mode="a") as lib:
        lib.add(generated_clip("wave", seconds=1.0))
    record = sorted((path / "index" / "log").glob("*.json"))[-1]
    good = record.read_bytes()
    for doc in ({"kind": "something-else"}, [], {**json.loads(good), "generation": "two"},
                {**json.loads(good), "chunks": "x"}, {**json.loads(good), "partitions": []}):
        record.write_text(json.dumps(doc))
        with pytest.raises(LibraryError) as err:
            Library(path)
        assert err.value.code == "SKM601", doc
        [report] = validate_path(path)
        assert report.codes == ["SKM601"]
    record.write_bytes(good)
    chunk = next((path / "index" / "chunks").glob("*.parquet"))
    chunk.write_bytes(chunk.read_bytes()[:40])  # a damaged chunk: the snapshot cannot be read, and says which
    with pytest.raises(LibraryError) as err:
        Library(path)
    assert err.value.code == "SKM601" and chunk.name in err.value.message


def test_a_torn_commit_leaves_the_previous_snapshot(tmp_path):
    path = tmp_path / "l.skm-lib"
    with Library(path, mode="a") as lib:
        lib.add(generated_clip("wave", seconds=1.0).replace(id="one"))
        lib.add(generated_clip("squat", seconds=1.0).replace(id="two"))
    record = sorted((path / "index" / "log").glob("*.json"))[-1]
    record.write_bytes(record.read_bytes()[:37])  # torn: a copy or a file system without atomic writes
    lib = Library(path)
    assert lib.ids() == ["one"] and lib.generation == int(record.stem) - 1
    with Library(path, mode="a") as lib:  # the next writer takes the torn generation's place
        lib.add(generated_clip("squat", seconds=1.0).replace(id="two"))
    assert Library(path).ids() == ["one", "two"] and all(r.is_valid() for r in validate_path(path))


@pytest.mark.parametrize("doc", [[], None, {"format_version": "0.2", "kind": "skillmotion-library", "assets": "x",
                                            "partitions": {}},
                                 {"format_version": "0.2", "kind": "skillmotion-library", "partitions": {},
                                  "assets": [{"id": "a", "offset": 0, "length": 1, "metadata": {}}]},
                                 {"format_version": "0.2", "kind": "skillmotion-library", "generation": "two",
                                  "partitions": {}, "assets": []}])
def test_a_legacy_index_of_the_wrong_shape_is_skm601(tmp_path, doc, capsys):
    from skillmotion_io.cli.main import main

    path = tmp_path / "old.skm-lib"
    path.mkdir()
    (path / "index.json").write_text(json.dumps(doc))
    with pytest.raises(LibraryError) as err:
        Library(path)
    assert err.value.code == "SKM601" and "index.json" in str(err.value.path)
    assert main(["library", "ls", str(path)]) == 1
    captured = capsys.readouterr()
    assert "SKM601" in captured.err and "internal error" not in captured.err and len(captured.err.splitlines()) == 1


def test_get_many_reads_the_same_assets_in_the_order_asked(tmp_path):
    from skillmotion_io.motion.synthetic import generated_clip

    assets = [generated_clip(skill, seconds=1.0 + i / 3, seed=i) for i, skill in
              enumerate(["wave", "squat", "walk_forward", "wave", "squat"])]
    assets = [a.replace(id=f"clip/{i}") for i, a in enumerate(assets)]
    with Library(tmp_path / "lib.skm-lib", mode="a") as lib:
        lib.add_many(assets)
    with Library(tmp_path / "lib.skm-lib") as lib:
        ids = ["clip/3", "clip/0", "clip/4"]
        many = lib.get_many(ids)
        assert [a.id for a in many] == ids
        for a in many:
            one = lib.get(a.id)
            assert a.trajectory.content_sha256() == one.trajectory.content_sha256()
            assert a.to_metadata() == one.to_metadata()


def test_atomic_writes_get_the_permissions_of_a_plain_write(tmp_path):
    import os
    import stat

    from skillmotion_io.atomic import atomic_directory, write_bytes_atomic

    old = os.umask(0o022)
    try:
        write_bytes_atomic(tmp_path / "a.bin", b"x")
        with atomic_directory(tmp_path / "d") as d:
            (d / "f").write_bytes(b"y")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.bin").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o755
