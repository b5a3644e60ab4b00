"""``skillmotion convert`` end to end: detection, admission, skipping, reruns, executors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_converters import write_source

from skillmotion_io.library.compact import dead_rows
from skillmotion_io.library.store import Library
from skillmotion_io.validation.validator import validate_path


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", *args], capture_output=True, text=True)


@pytest.fixture
def sources(tmp_path: Path) -> Path:
    d = tmp_path / "src" / "mydata"
    d.mkdir(parents=True)
    # seven different clips (their lengths 5 frames apart): one motion in seven files would be one asset
    for i, fmt in enumerate(("unitree-csv", "kimodo-csv", "beyondmimic-npz", "holosoma-npz", "phc-pkl", "gmr-pkl",
                             "hdmi-npz")):
        write_source(fmt, d, T=90 + 5 * i)
    (d / "README.md").write_text("not motion")
    (d / "LICENSE").write_text("MIT License\n\nCopyright ...")
    return tmp_path / "src"


@pytest.mark.slow
def test_convert_directory_admits_everything_and_skips_the_rest(sources, tmp_path):
    lib_path = tmp_path / "lib.skm-lib"
    res = run("convert", str(sources), "-o", str(lib_path), "--json", "--workers", "2")
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert report["assets"] == 7 and report["admitted"] == 7 and not report["failed"]
    skipped = sorted(Path(s["path"]).name for s in report["skipped"])
    assert "README.md" in skipped and "LICENSE" in skipped
    assert len(report["formats"]) == 7
    lib = Library(lib_path)
    assert len(lib) == 7 and all(e.status == "admitted" for e in lib.entries.values())
    entry = next(iter(lib.entries.values()))
    assert entry.metadata["semantic"]["provenance"]["licence"] == "MIT"
    assert entry.metadata["semantic"]["provenance"]["dataset"] == "mydata"
    assert all(r.is_valid() for r in validate_path(lib_path))
    assert json.loads((lib_path / "convert_report.json").read_text())["assets"] == 7
    again = json.loads(run("convert", str(sources), "-o", str(lib_path), "--json").stdout)
    assert again["assets"] == 0 and again["files_unchanged"] == 7
    assert Library(lib_path).generation == lib.generation  # nothing rewritten


@pytest.mark.slow
def test_bad_inputs_name_the_file_and_the_batch_goes_on(sources, tmp_path):
    d = sources / "mydata"
    (d / "broken.csv").write_text("1,2,3\n")
    (d / "empty.npz").write_bytes(b"")
    lib_path = tmp_path / "lib.skm-lib"
    res = run("convert", str(sources), "-o", str(lib_path), "--json")
    assert res.returncode == 1  # a file that claims a format by its extension but does not parse fails the job
    report = json.loads(res.stdout)
    assert report["admitted"] == 7  # ... and the others are converted all the same
    failed = {Path(f["path"]).name: f for f in report["failed"]}
    assert set(failed) == {"broken.csv", "empty.npz"}
    assert all(f["code"] == "SKM701" and f["error"].startswith("SKM701 damaged") for f in failed.values())
    assert "1 frames" in failed["broken.csv"]["error"]
    skipped = {Path(s["path"]).name for s in report["skipped"]}
    assert {"LICENSE", "README.md"} <= skipped and not skipped & set(failed)
    explicit = run("convert", str(d / "broken.csv"), "-o", str(lib_path))
    assert explicit.returncode == 1 and "broken.csv" in explicit.stdout + explicit.stderr
    assert "Traceback" not in explicit.stderr
    wrong_fps = run("convert", str(d / "clip_unitree-csv.csv"), "-o", str(lib_path), "--fps", "-3")
    assert wrong_fps.returncode == 2
    assert len(Library(lib_path)) == 7  # nothing lost or corrupted
    assert all(r.is_valid() for r in validate_path(lib_path))


@pytest.mark.slow
def test_interrupted_conversion_resumes(sources, tmp_path):
    lib_path = tmp_path / "lib.skm-lib"
    half = tmp_path / "half" / "mydata"
    half.mkdir(parents=True)
    for p in sorted((sources / "mydata").glob("clip*"))[:4]:
        shutil.copy(p, half / p.name)
    assert run("convert", str(tmp_path / "half"), "-o", str(lib_path)).returncode == 0
    first = len(Library(lib_path))
    assert 0 < first < 7
    res = json.loads(run("convert", str(sources), "-o", str(lib_path), "--json").stdout)
    assert len(Library(lib_path)) == 7 and res["assets"] == 7 - first


@pytest.mark.slow
def test_dask_cluster_runs_the_same_job(sources, tmp_path, capsys):
    """An in-process Dask cluster (no worker processes to start, nothing timed) converts what the local path does."""
    import logging

    dask = pytest.importorskip("dask")
    distributed = pytest.importorskip("distributed")
    from skillmotion_io.cli.main import main

    def convert(lib: Path, *extra: str) -> dict:
        capsys.readouterr()
        assert main(["convert", str(sources), "-o", str(lib), "--json", *extra]) == 0
        return json.loads(capsys.readouterr().out)

    local = convert(tmp_path / "local.skm-lib", "--workers", "1")
    with dask.config.set({"distributed.comm.timeouts.connect": "600s", "distributed.comm.timeouts.tcp": "600s"}), \
            distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, memory_limit=0,
                                     dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        on_dask = convert(tmp_path / "dask.skm-lib", "--scheduler", cluster.scheduler_address)
    assert on_dask["admitted"] == local["admitted"] == 7
    assert sorted(on_dask["assets_detail"], key=lambda a: a["id"]) == sorted(local["assets_detail"],
                                                                            key=lambda a: a["id"])
    a, b = Library(tmp_path / "local.skm-lib"), Library(tmp_path / "dask.skm-lib")
    assert sorted(a.ids()) == sorted(b.ids())
    for aid in a.ids():
        assert a.entry(aid).metadata["trajectory"]["content_sha256"] == b.entry(aid).metadata["trajectory"][
            "content_sha256"]


@pytest.mark.slow
def test_convert_all_shared_motions(shared_motions, tmp_path):
    lib_path = tmp_path / "all.skm-lib"
    res = run("convert", str(shared_motions), "-o", str(lib_path), "--json")
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert report["assets"] == 135 and not report["failed"]
    held = len(Library(lib_path))  # the statuses count what the library holds, merged duplicates not
    assert report["admitted"] + report["repaired"] + report["quarantined"] == held == 135 - report["assets_merged"]
    assert not any(dead_rows(Library(lib_path)).values())  # a fresh convert leaves no dead rows
    for a in report["assets_detail"]:
        if a["status"] != "admitted":
            assert a["reasons"], a  # never without a stated reason
    # the two Kimodo clips that exceed joint limits by 0.012 and 0.018 rad are clipped, not dropped
    repaired = {a["id"] for a in report["assets_detail"] if a["status"] == "repaired"}
    assert repaired == {"protomotions_kimodo/output_dance.csv", "protomotions_kimodo/output_jumpjack.csv"}
    lib = Library(lib_path)
    assert {e.metadata["semantic"]["provenance"]["source_kind"] for e in lib.entries.values()} == {"motion_library"}


@pytest.mark.slow
def test_library_ls_show_stats(sources, tmp_path):
    lib_path = tmp_path / "lib.skm-lib"
    assert run("convert", str(sources), "-o", str(lib_path)).returncode == 0
    rows = json.loads(run("library", "ls", str(lib_path), "--json").stdout)
    assert len(rows) == 7 and all({"id", "label", "status"} <= set(r) for r in rows)
    some = rows[0]["id"]
    shown = json.loads(run("library", "show", str(lib_path), some, "--json").stdout)
    assert shown["id"] == some and shown["evidence"][0]["check"] == "format_validation"
    stats = json.loads(run("library", "stats", str(lib_path), "--json").stdout)
    assert stats["assets"] == 7 and stats["status"] == {"admitted": 7}
    assert json.loads(run("library", "ls", str(lib_path), "--status", "quarantined", "--json").stdout) == []
    text = run("library", "ls", str(lib_path))
    assert text.returncode == 0 and "7 assets" in text.stdout
    missing = run("library", "show", str(lib_path), "nope")
    assert missing.returncode == 1 and "SKM602" in missing.stderr
    # the words the command's help uses work too: list, count, remove
    assert json.loads(run("library", "list", str(lib_path), "--json").stdout) == rows
    assert json.loads(run("library", "count", str(lib_path), "--json").stdout) == stats
    gone = run("library", "remove", str(lib_path), some, "--json")
    assert gone.returncode == 0, gone.stderr
    assert some not in {r["id"] for r in json.loads(run("library", "list", str(lib_path), "--json").stdout)}


@pytest.mark.slow
def test_segmentation_of_long_clips(shared_motions, tmp_path):
    lib_path = tmp_path / "seg.skm-lib"
    src = shared_motions / "g1_moves" / "dance" / "J_Dance2_Salsa"
    res = run("convert", str(src), "-o", str(lib_path), "--segment", "--min-seconds", "3", "--max-seconds", "8",
              "--json")
    assert res.returncode == 0, res.stderr
    lib = Library(lib_path)
    csv_segments = [e for e in lib.entries.values() if e.id.startswith("g1_moves/J_Dance2_Salsa.csv#")]
    assert len(csv_segments) >= 4  # a 36 s clip
    durations = [e.metadata["semantic"]["attributes"]["duration_s"] for e in csv_segments]
    assert all(d <= 8.0 + 1e-9 for d in durations) and all(d >= 3.0 - 1e-9 for d in durations[:-1])
    ranges = [e.metadata["semantic"]["provenance"]["source_frame_range"] for e in csv_segments]
    assert all(a[1] - 1 == b[0] for a, b in zip(ranges, ranges[1:]))  # contiguous, sharing the cut frame
    for e in csv_segments:
        assert e.metadata["semantic"]["provenance"]["parents"] == ["g1_moves/J_Dance2_Salsa.csv"]
        assert e.metadata["semantic"]["provenance"]["dataset"] == "g1_moves"
    assert all(r.is_valid() for r in validate_path(lib_path))


@pytest.mark.slow
def test_user_alias_file_sets_labels_and_aliases(sources, tmp_path):
    aliases = tmp_path / "aliases.json"
    aliases.write_text(json.dumps({"labels": {"*.csv": "salsa"}, "aliases": {"salsa": ["latin dance"]}}))
    lib = tmp_path / "lib.skm-lib"
    res = run("convert", str(sources), "-o", str(lib), "--aliases", str(aliases), "--json")
    assert res.returncode == 0, res.stderr
    with Library(lib) as library:
        labels = {aid: library.get(aid).semantic for aid in library.ids()}
    csv = [s for aid, s in labels.items() if ".csv" in aid]
    assert csv and all(s.label == "salsa" and "latin dance" in s.aliases for s in csv)
    assert all(s.label != "salsa" for aid, s in labels.items() if ".csv" not in aid)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"labels": {"*": "Not A Label"}}))
    res = run("convert", str(sources), "-o", str(tmp_path / "other.skm-lib"), "--aliases", str(bad))
    assert res.returncode == 2 and "labels/*" in res.stderr and not (tmp_path / "other.skm-lib").exists()
