"""Library format 0.3: kills during a commit, 0.2 libraries read and upgraded losslessly, asset files added
through the gate, and the index read by pyarrow alone."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import orjson
import pytest

from skillmotion_io import write_asset
from skillmotion_io.cli.main import main
from skillmotion_io.core.errors import LibraryError
from skillmotion_io.library.legacy import legacy_document
from skillmotion_io.library.store import Library
from skillmotion_io.library.table import metadata_sha256
from skillmotion_io.motion.synthetic import generated_clip
from skillmotion_io.validation.validator import validate_path

CREATED = "2026-01-01T00:00:00Z"
KILL = """
import os, signal, sys
from skillmotion_io.library import commit, snapshot, store
from skillmotion_io.motion.synthetic import generated_clip

kill_at, seen = int(sys.argv[2]), []

def step(name):
    seen.append(name)
    print(name, flush=True)
    if len(seen) == kill_at:
        os.kill(os.getpid(), signal.SIGKILL)

def around(module, name):
    inner = getattr(module, name)
    def wrapped(*a, **k):
        step(f"before {name}")
        out = inner(*a, **k)
        step(f"after {name}")
        return out
    setattr(module, name, wrapped)

for module, name in ((commit, "write_parquet"), (commit, "write_metadata"), (snapshot, "write_shared"),
                     (snapshot, "commit_record")):
    around(module, name)
with store.Library(sys.argv[1], mode="a") as lib:
    lib.add_many([generated_clip("squat", seconds=1.0, seed=50 + i, created="2026-01-01T00:00:00Z")
                  .replace(id=f"new/{i}") for i in range(3)]
                 + [generated_clip("wave", seconds=1.0, seed=60, profile_name="unitree_g1_23dof",
                                   created="2026-01-01T00:00:00Z").replace(id="new/23")])
step("done")
"""


def _assets(n: int, prefix: str = "a"):
    return [generated_clip(("wave", "squat", "walk_forward")[i % 3], seconds=1.0 + i % 3, seed=i, created=CREATED)
            .replace(id=f"{prefix}/{i}") for i in range(n)]


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("small") / "lib.skm-lib"
    with Library(path, mode="a") as lib:
        lib.add_many(_assets(6))
        lib.remove(["a/1"])
    return path


def test_sigkill_at_every_step_of_a_commit_leaves_the_old_or_the_new_snapshot(small, tmp_path):
    before = set(Library(small).ids())
    steps = subprocess.run([sys.executable, "-c", KILL, str(shutil.copytree(small, tmp_path / "probe")), "0"],
                           capture_output=True, text=True, timeout=120).stdout.split("\n")
    steps = [s for s in steps if s]
    assert steps[-1] == "done" and "before commit_record" in steps
    outcomes = []
    for k in range(1, len(steps)):
        path = shutil.copytree(small, tmp_path / f"kill{k}")
        res = subprocess.run([sys.executable, "-c", KILL, str(path), str(k)], capture_output=True, text=True,
                             timeout=120)
        assert res.returncode == -signal.SIGKILL, res.stderr
        ids = set(Library(path).ids())
        new = before | {"new/0", "new/1", "new/2", "new/23"}
        assert ids in (before, new), (steps[k - 1], ids)
        outcomes.append("new" if ids == new else "old")
        assert all(r.is_valid() for r in validate_path(path)), steps[k - 1]
        with Library(path, mode="a") as lib:  # the next writer commits over what the killed one left
            lib.add(generated_clip("wave", seconds=1.0, seed=77, created=CREATED).replace(id="after"))
        assert set(Library(path).ids()) == ids | {"after"}
        assert all(r.is_valid() for r in validate_path(path))
    committed = steps.index("after commit_record")  # killed once the record exists: the new snapshot
    assert outcomes == ["old"] * committed + ["new"] * (len(outcomes) - committed), list(zip(steps, outcomes))


def test_a_read_only_library_opens_for_reading(small, tmp_path):
    path = shutil.copytree(small, tmp_path / "ro.skm-lib")
    for p in [path, *path.rglob("*")]:
        p.chmod(0o555 if p.is_dir() else 0o444)
    before = {p: p.stat().st_mtime_ns for p in path.rglob("*")}
    try:
        lib = Library(path)
        assert len(lib) == 5 and lib.get("a/2").id == "a/2"
        assert all(r.is_valid() for r in validate_path(path))
        lib.close()
        assert {p: p.stat().st_mtime_ns for p in path.rglob("*")} == before  # a reader writes nothing
        if os.geteuid() != 0:  # permissions do not bind root
            with pytest.raises((LibraryError, PermissionError, OSError)), Library(path, mode="a") as writer:
                writer.add(generated_clip("wave", seconds=1.0))
    finally:
        for p in [path, *path.rglob("*")]:
            p.chmod(0o755 if p.is_dir() else 0o644)


def _as_0_2(src: Path, dest: Path) -> Path:
    """The same library as a format-0.2 writer left it: one index.json, the same partition arrays."""
    dest.mkdir()
    shutil.copytree(src / "parts", dest / "parts")
    shutil.copy(src / "zarr.json", dest / "zarr.json")
    with Library(src) as lib:
        doc = legacy_document(lib.generation, lib.partitions, lib.entries.values(), removed=lib.removed)
    (dest / "index.json").write_bytes(orjson.dumps(doc))
    return dest


def test_a_0_2_library_reads_and_upgrades_losslessly(small, tmp_path, capsys):
    old = _as_0_2(small, tmp_path / "old.skm-lib")
    with Library(old) as lib:
        assert lib.format_version == "0.2" and len(lib) == 5
        before = {e.id: (e.content_sha256, metadata_sha256(e.metadata)) for e in lib.entries.values()}
        frames = {aid: lib.get(aid).trajectory.content_sha256() for aid in lib.ids()}
    with pytest.raises(LibraryError) as err, Library(old, mode="a") as writer:
        writer.add(generated_clip("wave", seconds=1.0))
    assert err.value.code == "SKM202" and "upgrade" in err.value.message
    capsys.readouterr()
    assert main(["library", "upgrade", str(old), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format_before"] == "0.2" and doc["format_after"] == "0.3" and doc["checksums_equal"] == 5
    assert not (old / "index.json").exists()
    with Library(old) as lib:
        assert lib.format_version == "0.3" and lib.removed == Library(small).removed
        assert {e.id: (e.content_sha256, metadata_sha256(e.metadata)) for e in lib.entries.values()} == before
        assert {aid: lib.get(aid).trajectory.content_sha256() for aid in lib.ids()} == frames
    assert all(r.is_valid() for r in validate_path(old))
    assert main(["library", "upgrade", str(old)]) == 0 and "already format 0.3" in capsys.readouterr().out


def test_library_add_takes_asset_files_through_the_gate(tmp_path, capsys):
    assets = _assets(3)
    files = [tmp_path / "a.skm.zip", tmp_path / "b.skm.zarr", tmp_path / "c.mcap"]
    for asset, f in zip(assets, files):
        write_asset(asset, f)
    damaged = tmp_path / "d.skm.zip"
    damaged.write_bytes(files[0].read_bytes()[:300])
    lib = tmp_path / "lib.skm-lib"
    capsys.readouterr()
    assert main(["library", "add", str(lib), *map(str, files), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["added"] == 3 and doc["assets"] == 3 and not doc["failed"]
    with Library(lib) as opened:
        for asset in assets:
            assert opened.get(asset.id).trajectory.content_sha256() == asset.trajectory.content_sha256()
            assert asset.status == "pending" and opened.entry(asset.id).status == "admitted"  # gated on the way in
            assert "format_validation" in opened.entry(asset.id).row["evidence"]
    assert main(["library", "add", str(lib), str(damaged), str(files[0])]) == 1
    captured = capsys.readouterr()
    assert "d.skm.zip" in captured.err and "SKM" in captured.err and "Traceback" not in captured.err
    assert "0 added" not in captured.out and len(Library(lib)) == 3


def test_convert_accepts_asset_files(tmp_path, capsys):
    folder = tmp_path / "mine"
    folder.mkdir()
    assets = _assets(2)
    write_asset(assets[0], folder / "one.skm.zip")
    write_asset(assets[1], folder / "two.skm.zarr")
    (folder / "notes.txt").write_text("not a motion")
    lib = tmp_path / "conv.skm-lib"
    assert main(["convert", str(folder), "-o", str(lib), "--json", "--no-levelling"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["formats"] == {"skillmotion": 2} and len(Library(lib)) == 2


def test_the_index_reads_with_pyarrow_alone(small, tmp_path):
    """The documented query (docs/library.md): the live rows by the table rule, counted per label and status,
    without this package."""
    query = (Path(__file__).resolve().parents[1] / "docs" / "library.md").read_text().split("<!-- index-query -->")[1]
    code = query.split("```python")[1].split("```")[0].replace("LIB.skm-lib", str(small))
    res = subprocess.run([sys.executable, "-c", "import sys; sys.modules['skillmotion_io'] = None\n" + code],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    counts = {tuple(json.loads(line)[:2]): json.loads(line)[2] for line in res.stdout.splitlines()}
    with Library(small) as lib:
        expected: dict[tuple[str, str], int] = {}
        for e in lib.entries.values():
            expected[(e.label, e.status)] = expected.get((e.label, e.status), 0) + 1
    assert counts == expected
