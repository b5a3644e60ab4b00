"""Boundary profiles in the library: written on add, verified on read, rebuilt by reindex, and the
composer screening candidates from them composes exactly what it composes from loaded clips."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import zarr

from skillmotion_composer.api import compose_labels
from skillmotion_composer.clip import Clip
from skillmotion_composer.errors import CompositionError
from skillmotion_composer.library_source import SkillSource
from skillmotion_io.cli.main import main as cli_main
from skillmotion_io.ingest.admission import admit
from skillmotion_io.library.boundary_profiles import profile_of, read_profiles
from skillmotion_io.library.compact import compact_library
from skillmotion_io.library.reindex import reindex_library
from skillmotion_io.library.store import Library
from skillmotion_io.motion.standing import make_standing_asset
from tests.library_edit import edit_index, latest_record_path, strip_profiles

FIELDS = ("frames", "q", "qd", "qdd", "height", "v_heading", "contacts", "confidence", "vertical", "root_speed",
          "joint_speed", "speed_p95")
PLANS = [["walk", "karate", "squat", "karate", "kick"], ["dance", "karate", "jump forward", "karate"],
         ["basic walk", "karate", "walk", "single foot balance", "karate", "squat"], ["squat", "dance"]]


@pytest.fixture(scope="module")
def real_library(shared_motions, tmp_path_factory) -> Path:
    """Real clips converted with segmentation (as 'skillmotion convert --segment'), and a standing asset."""
    from skillmotion.pipeline import convert_into_library

    path = tmp_path_factory.mktemp("profiles") / "lib.skm-lib"
    report = convert_into_library([shared_motions / "gmt", shared_motions / "g1_moves" / "karate",
                                   shared_motions / "asap"], path, segment=True, workers=1)
    assert not report["failed"] and report["admitted"] > 100
    with Library(path, mode="a") as lib:
        lib.add(admit(make_standing_asset(), motion=True))
    return path


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(".lock"))
    return dst


def _strip_profiles(path: Path) -> None:
    """The library as a writer from before boundary profiles left it: no records, no arrays."""
    edit_index(path, strip_profiles)
    for arr in path.glob("parts/*/profiles*"):
        shutil.rmtree(arr)


def _compositions(path: Path, plans: list[list[str]], methods: tuple[str, ...] = ("choreo",)):
    """Per plan and method: the composed arrays' checksum and composition; and the sources' notes and reads."""
    out, notes, reads = [], [], []
    with Library(path) as lib:
        for plan in plans:
            source = SkillSource.from_library(lib, set(plan))
            for method in methods:
                c = compose_labels(plan, source, method=method)
                comp = c.asset.semantic.provenance.composition.to_dict()
                out.append((c.asset.trajectory.content_sha256(), json.dumps(comp, sort_keys=True)))
            notes.append(source.notes)
            clips = [c for cs in source.clips.values() for c in cs]
            reads.append((sum(c.loaded for c in clips), len(clips)))
    return out, notes, reads


@pytest.mark.slow
def test_add_writes_each_assets_profile_as_the_composer_computes_it(real_library):
    with Library(real_library) as lib:
        read = read_profiles(lib, lib.ids())
        assert not read.unusable and len(read.profiles) == len(lib)
        for pid, part in lib.partitions.items():
            assert part.profiles is not None and part.profiles.array == f"parts/{pid}/profiles"
        for aid in lib.ids()[::7]:
            asset = lib.get(aid)
            stored, loaded = read.profiles[aid], Clip(asset).profile
            assert stored.frames.tolist() == list(asset.boundary.entry.candidates)
            for f in FIELDS:  # bit for bit: one function computes both
                a, b = getattr(stored, f), getattr(loaded, f)
                assert a.shape == b.shape and np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes(), \
                    (aid, f)
            assert lib.entry(aid).profile.content_sha256 == asset.trajectory.content_sha256()


@pytest.mark.slow
def test_compositions_are_identical_with_and_without_profiles(real_library, tmp_path):
    bare = _copy(real_library, tmp_path / "bare.skm-lib")
    _strip_profiles(bare)
    methods = ("choreo", "direct", "hermite", "stand-bridge", "motion-matching")
    with_profiles, notes, _ = _compositions(real_library, PLANS, methods)
    without, bare_notes, bare_reads = _compositions(bare, PLANS, methods)
    assert with_profiles == without
    assert notes == [()] * len(PLANS) and all("reindex" in n[0] and "missing" in n[0] for n in bare_notes)
    assert all(loaded == total for loaded, total in bare_reads)  # without profiles every candidate is read
    _, _, reads = _compositions(real_library, PLANS)  # CHOREO screens from the profiles alone
    for (loaded, total), plan in zip(reads, PLANS):  # and reads the clips it splices (and the standing one)
        assert loaded <= len(plan) + 1 < total and (total > 100 or "karate" not in plan), (loaded, total)


@pytest.mark.slow
def test_reindex_stores_the_same_profiles_once_and_atomically(real_library, tmp_path, capsys):
    bare = _copy(real_library, tmp_path / "bare.skm-lib")
    _strip_profiles(bare)
    assert cli_main(["library", "reindex", str(bare), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)  # exactly one JSON document
    with Library(real_library) as ref, Library(bare) as lib:
        assert doc["profiled"] == doc["missing"] == len(lib) and doc["generation"] == doc["generation_before"] + 1
        assert all(p.profiles is not None and p.profiles.array.endswith(f"-{doc['generation']}")
                   for p in lib.partitions.values())
        ours, theirs = read_profiles(lib, lib.ids()), read_profiles(ref, ref.ids())
        assert not ours.unusable and set(ours.profiles) == set(theirs.profiles)
        for aid, p in ours.profiles.items():
            assert lib.entry(aid).profile.sha256 == ref.entry(aid).profile.sha256
            assert np.array_equal(p.q, theirs.profiles[aid].q)
    index = latest_record_path(bare).read_bytes()
    again = reindex_library(bare)
    assert again.profiled == 0 and again.kept == len(ours.profiles) and latest_record_path(bare).read_bytes() == index
    assert _compositions(bare, PLANS[:2])[0] == _compositions(real_library, PLANS[:2])[0]


@pytest.mark.slow
def test_a_stale_profile_is_not_used_and_the_asset_is_read(real_library, tmp_path):
    """An asset replaced by a writer that kept its old profile: the record's checksum no longer matches."""
    lib_path = _copy(real_library, tmp_path / "stale.skm-lib")
    with Library(lib_path, mode="a") as lib:
        aid = sorted(e.id for e in lib.query(label="karate"))[3]
        old = lib.get(aid)
        old_record = lib.entry(aid).profile.to_dict()
        q = np.array(old.trajectory.joint_pos)
        q[:, 3] += 0.05  # the asset changes
        lib.add(old.replace(trajectory=old.trajectory.with_arrays(joint_pos=q)), replace=True)

    def keep_old_record(doc, rows):  # ... and its profile still describes the old content
        row = next(r for r in rows if r["id"] == aid)
        row.update(profile_offset=old_record["offset"], profile_count=old_record["count"],
                   profile_content_sha256=old_record["content_sha256"], profile_sha256=old_record["sha256"])

    edit_index(lib_path, keep_old_record)
    with Library(lib_path) as lib:
        read = read_profiles(lib, lib.ids())
        assert read.stale == [aid] and not read.missing and not read.damaged
        source = SkillSource.from_library(lib, {"karate", "walk"})
        assert len(source.notes) == 1 and "1 stale" in source.notes[0] and "reindex" in source.notes[0]
        assert next(c for c in source.clips["karate"] if c.id == aid).loaded
    bare = _copy(lib_path, tmp_path / "stale-bare.skm-lib")
    _strip_profiles(bare)
    plans = [["walk", "karate", "walk", "karate"], ["squat", "karate", "kick"]]
    assert _compositions(lib_path, plans)[0] == _compositions(bare, plans)[0]
    assert reindex_library(lib_path).stale == 1 and not read_profiles(Library(lib_path), [aid]).unusable


@pytest.mark.slow
def test_damaged_profile_rows_or_arrays_fall_back_to_the_frames(real_library, tmp_path):
    lib_path = _copy(real_library, tmp_path / "damaged.skm-lib")
    with Library(lib_path) as lib:
        aid = sorted(e.id for e in lib.query(label="karate"))[5]
        rec, part = lib.entry(aid).profile, lib.partitions[lib.entry(aid).partition]
    arr = zarr.open_array(str(lib_path / part.profiles.array), mode="r+")
    rows = np.asarray(arr[rec.offset:rec.offset + rec.count])
    rows[:, 5] += 0.3  # a joint position of every candidate, silently changed
    arr[rec.offset:rec.offset + rec.count] = rows
    plans = [["walk", "karate", "squat"], ["karate", "karate"]]
    with Library(lib_path) as lib:
        assert read_profiles(lib, lib.ids()).damaged == [aid]
    bare = _copy(lib_path, tmp_path / "bare.skm-lib")
    _strip_profiles(bare)
    assert _compositions(lib_path, plans)[0] == _compositions(bare, plans)[0]
    for chunk in (lib_path / part.profiles.array).rglob("c/*/*"):
        chunk.write_bytes(b"not zstd")  # the whole array unreadable
    with Library(lib_path) as lib:
        read = read_profiles(lib, lib.ids())
        held = [e.id for e in lib.entries.values() if e.partition == lib.entry(aid).partition]
        assert sorted(read.damaged) == sorted(held) and "damaged" in (read.note(lib_path) or "")
    assert _compositions(lib_path, plans)[0] == _compositions(bare, plans)[0]


@pytest.mark.slow
def test_compaction_carries_the_live_assets_profiles(real_library, tmp_path):
    lib_path = _copy(real_library, tmp_path / "compact.skm-lib")
    with Library(lib_path, mode="a") as lib:
        gone = sorted(e.id for e in lib.query(label="karate"))[::3]
        lib.remove(gone)
        before = {aid: e.profile.sha256 for aid, e in lib.entries.items()}
    result = compact_library(lib_path)
    assert result.partitions_rewritten and any(a.split("/")[-1].startswith("profiles") for a in result.arrays_removed)
    with Library(lib_path) as lib:
        read = read_profiles(lib, lib.ids())
        assert not read.unusable and {aid: lib.entry(aid).profile.sha256 for aid in lib.ids()} == before
        assert all(p.profiles is None or p.profiles.array.endswith(f"-{lib.generation}")
                   for pid, p in lib.partitions.items() if pid in result.partitions_rewritten)


def test_a_clip_whose_asset_changed_under_the_composer_is_refused(real_library, tmp_path):
    lib_path = _copy(real_library, tmp_path / "moving.skm-lib")
    with Library(lib_path) as lib:
        aid = lib.query(label="squat")[0].id
        read = read_profiles(lib, [aid])
        other = lib.get(lib.query(label="kick")[0].id)
        clip = Clip.indexed(lib.entry(aid).metadata, read.profiles[aid], lambda: other.replace(id=aid))
        assert not clip.loaded and clip.state(clip.entry_frames[0]).q.shape == (29,)  # the profile serves ranking
        with pytest.raises(CompositionError, match="changed in the library"):
            _ = clip.q
        assert profile_of(lib.get(aid)).frames.tolist() == list(clip.entry_frames)


def test_the_compose_benchmark_reads_only_the_spliced_clips_from_disk(real_library):
    from skillmotion_bench.bench_compose import compose_from_disk, measure_compose

    composed, counts = compose_from_disk(real_library)
    plan = composed.asset.semantic.provenance.composition.plan
    assert len(plan) == 8 and counts["candidates"] > 100 and counts["clips_read"] <= len(plan) + 1
    timing = measure_compose((500,), libraries={500: real_library}, repeats=2)
    doc = timing.to_dict()
    assert set(doc) == {"ms_8_skills_500_assets_incl_load", "sizes"} and doc["sizes"][0]["repeats"] == 2
    assert doc["sizes"][0]["assets"] == len(Library(real_library)) - 1  # the standing asset left out
    assert timing.ms_8_skills_500_assets_incl_load == timing.sizes[0].ms_incl_load > 0


def test_a_profiles_array_outside_its_partition_is_refused(real_library, tmp_path, capsys):
    lib_path = _copy(real_library, tmp_path / "foreign.skm-lib")
    pids = []

    def foreign(doc, rows):
        pids.append(next(iter(doc["partitions"])))
        doc["partitions"][pids[0]]["profiles"]["array"] = "../../elsewhere/profiles"

    edit_index(lib_path, foreign)
    pid = pids[0]
    assert cli_main(["library", "reindex", str(lib_path)]) == 1
    err = capsys.readouterr().err
    assert "SKM601" in err and f"partitions.{pid}.profiles.array" in err and "index/log/" in err
    assert "Traceback" not in err
