"""Several writers on one library at once lose nothing and corrupt nothing; readers see committed states.

Two ``skillmotion convert`` processes (disjoint real clips) and one ``skillmotion compose -L LIB -o LIB``
start together on one library while this process reads it in a loop. Writers take turns on the
library's writer lock; a reader only ever sees a committed index whose every asset reads back with
its content checksum, and the states it sees only grow.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from skillmotion_io.cli.main import main
from skillmotion_io.library.store import Library
from skillmotion_io.model.trajectory import content_sha256
from skillmotion_io.validation.validator import validate_path

BASE = ("gmt/motions/walk_stand.pkl", "gmt/motions/squat.pkl")
SET_A = ("twist2/example_motions/0807_yanjie_walk_001.pkl", "twist2/example_motions/0807_yanjie_walk_003.pkl",
         "twist2/example_motions/0807_yanjie_walk_008.pkl")
SET_B = ("gmt/motions/kick_walk.pkl", "gmt/motions/dance_waltz.pkl", "gmt/motions/airkick_stand.pkl")
COMPOSED = "composed/choreo/walk+squat"


def _cli(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "skillmotion_io.cli.main", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _observe(path: Path) -> tuple[int, frozenset[str]]:
    """One reader's view: the committed generation and ids, every asset read back against its checksum."""
    with Library(path) as lib:
        ids = lib.ids()
        for asset in lib.get_many(ids):
            stored = lib.entry(asset.id).metadata["trajectory"]["content_sha256"]
            assert content_sha256(asset.trajectory.arrays()) == stored, asset.id  # hashed here, not the read's
        return lib.generation, frozenset(ids)


@pytest.mark.slow
def test_two_converts_and_a_compose_at_once(shared_motions, tmp_path, capsys):
    for rel in BASE + SET_A + SET_B:
        if not (shared_motions / rel).is_file():
            pytest.skip(f"{rel} not in the shared motions")
    lib = tmp_path / "lib.skm-lib"
    assert main(["convert", *(str(shared_motions / c) for c in BASE), "-o", str(lib), "--workers", "1"]) == 0
    assert main(["library", "add-standing", str(lib)]) == 0
    capsys.readouterr()
    base = set(Library(lib).ids())

    procs = [_cli("convert", *(str(shared_motions / c) for c in SET_A), "-o", str(lib), "--workers", "1"),
             _cli("convert", *(str(shared_motions / c) for c in SET_B), "-o", str(lib), "--workers", "1"),
             _cli("compose", "--plan", "walk,squat", "-L", str(lib), "-o", str(lib))]
    seen = [_observe(lib)]
    while any(p.poll() is None for p in procs):
        seen.append(_observe(lib))
        time.sleep(0.02)
    seen.append(_observe(lib))
    for p in procs:
        out, err = p.communicate()
        assert p.returncode == 0, (p.args, err)
        assert "Traceback" not in err

    for (g0, ids0), (g1, ids1) in zip(seen, seen[1:]):  # committed states only grow, in generation order
        assert g0 <= g1 and ids0 <= ids1 and (g0 < g1 or ids0 == ids1)
    final = Library(lib)
    converted = {e.metadata["semantic"]["provenance"].get("original_file") or "" for e in final.entries.values()}
    assert {Path(c).name for c in SET_A + SET_B} <= {Path(c).name for c in converted}
    assert set(final.ids()) >= base | {COMPOSED} and len(final) == len(base) + len(SET_A) + len(SET_B) + 1
    assert final.generation == Library(lib).generation and final.generation >= 5  # base 2 + three writers
    reports = validate_path(lib)
    assert len(reports) == len(final) and all(r.is_valid() for r in reports), [r.codes for r in reports]
    print(f"\n{len(seen)} reader views over {len({g for g, _ in seen})} committed generations; "
          f"{len(final)} assets at the end, none lost")


@pytest.mark.slow
def test_two_converts_creating_one_library_make_it_once(shared_motions, tmp_path):
    """The library is created under the writer lock: neither creator wipes what the other committed."""
    lib = tmp_path / "new.skm-lib"
    procs = [_cli("convert", *(str(shared_motions / c) for c in clips), "-o", str(lib), "--workers", "1",
                  "--no-levelling") for clips in (SET_A, SET_B)]
    for p in procs:
        _, err = p.communicate()
        assert p.returncode == 0, err
    assert len(Library(lib)) == len(SET_A) + len(SET_B)
    assert all(r.is_valid() for r in validate_path(lib))


def test_a_library_is_never_created_over_other_files(tmp_path, capsys):
    folder = tmp_path / "my_data"
    (folder / "sub").mkdir(parents=True)
    (folder / "notes.txt").write_text("precious")
    before = sorted(p.relative_to(folder) for p in folder.rglob("*"))
    assert main(["library", "add-standing", str(folder)]) == 1
    err = capsys.readouterr().err
    assert "SKM601" in err and "refusing" in err and "notes.txt" in err
    assert sorted(p.relative_to(folder) for p in folder.rglob("*")) == before  # not a byte written or deleted
    assert (folder / "notes.txt").read_text() == "precious"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["library", "add-standing", str(empty)]) == 0 and len(Library(empty)) == 1
