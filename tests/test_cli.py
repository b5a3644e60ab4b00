"""The CLI as a user runs it: exit codes, JSON output, ids, no tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from skillmotion_io.codecs import write_asset
from skillmotion_io.io import read_asset
from skillmotion_io.library.store import Library


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "skillmotion_io.cli.main", *args]


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(cli(*args), capture_output=True, text=True, cwd=cwd)


@pytest.mark.slow
def test_help_lists_the_commands():
    out = run("--help")
    assert out.returncode == 0
    for command in ("validate", "info", "convert-codec", "demo"):
        assert command in out.stdout
    sub = run("validate", "--help")
    assert "--select" in sub.stdout and "Exit codes" in sub.stdout


def _subparsers(parser, path=()):
    """(command path, parser) for every command and subcommand under ``parser``."""
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*path, name), sub
                yield from _subparsers(sub, (*path, name))


@pytest.mark.slow
def test_every_command_and_subcommand_has_help_that_renders():
    """A help text is a %-format string: a literal '%' in one (a profile's '+-10 %') broke ``run --help``."""
    from skillmotion.cli import build_parser

    commands = list(_subparsers(build_parser()))
    assert len(commands) >= 10 and ("run",) in [c for c, _ in commands]
    for path, sub in commands:
        text = sub.format_help()
        assert "usage:" in text, path
    out = subprocess.run([sys.executable, "-m", "skillmotion.cli", "run", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "--perturb PROFILE" in out.stdout and "+-10 %" in out.stdout and not out.stderr


@pytest.mark.slow
def test_validate_exit_codes_and_json(wave, tmp_path):
    good = write_asset(wave, tmp_path / "good.skm.zarr")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 20)
    ok = run("validate", str(good))
    assert ok.returncode == 0 and "1 valid" in ok.stdout
    res = run("validate", "--json", str(good), str(bad))
    assert res.returncode == 1
    reports = json.loads(res.stdout)  # nothing but JSON on stdout
    assert [r["valid"] for r in reports] == [True, False]
    assert reports[0]["id"] == wave.id
    assert reports[1]["findings"][0]["code"] == "SKM106"
    assert "Traceback" not in res.stderr
    usage = run("validate", "--select", "XYZ9", str(good))
    assert usage.returncode == 2 and "XYZ9" in usage.stderr
    empty = run("validate", str(tmp_path / "nothing-here"))
    assert empty.returncode == 2 and "SKM001" in empty.stderr  # a missing input, as in every command
    (tmp_path / "emptydir").mkdir()
    assert run("validate", str(tmp_path / "emptydir")).returncode == 2


@pytest.mark.slow
def test_validate_directory_in_parallel(wave, tmp_path):
    for i in range(20):
        write_asset(wave.replace(id=f"w/{i}"), tmp_path / "many" / f"w{i}.skm.zip")
    (tmp_path / "many" / "README.txt").write_text("not an asset")
    res = run("validate", "--json", "--workers", "2", str(tmp_path / "many"))
    assert res.returncode == 0
    assert sorted(r["id"] for r in json.loads(res.stdout)) == sorted(f"w/{i}" for i in range(20))


@pytest.mark.slow
def test_strict_makes_warnings_fail(tmp_path):
    from skillmotion_io.motion.synthetic import generated_clip

    fast = generated_clip("wave", seconds=3.0, fps=50.0, seed=1, created="2026-01-01T00:00:00Z")  # valid, not 30 Hz
    path = write_asset(fast, tmp_path / "fast.mcap")
    assert run("validate", str(path)).returncode == 0
    res = run("validate", "--strict", str(path))
    assert res.returncode == 1 and "SKM307" in res.stdout


@pytest.mark.slow
def test_info_on_asset_library_and_id(wave, walk, tmp_path):
    path = write_asset(wave, tmp_path / "w.mcap")
    res = run("info", "--json", str(path))
    summary = json.loads(res.stdout)
    assert summary["id"] == wave.id and summary["frames"] == wave.trajectory.num_frames
    assert summary["fps"] == 30.0 and summary["embodiment"] == "unitree_g1_29dof"
    lib = tmp_path / "lib.skm-lib"
    with Library(lib, mode="a") as store:
        store.add_many([wave, walk])
    res = run("info", "--json", str(lib))
    assert json.loads(res.stdout)["assets"] == 2
    res = run("info", "--json", "--library", str(lib), walk.id)
    assert json.loads(res.stdout)["label"] == "walk forward"
    res = run("info", f"{lib}#{walk.id}")
    assert res.returncode == 0 and "walk forward" in res.stdout
    missing = run("info", "--library", str(lib), "generated/nope")
    assert missing.returncode == 1 and "SKM602" in missing.stderr and "Traceback" not in missing.stderr
    nofile = run("info", str(tmp_path / "absent.skm.zarr"))
    assert nofile.returncode == 2 and "--library" in nofile.stderr


@pytest.mark.slow
def test_convert_codec_between_all_containers(wave, tmp_path):
    src = write_asset(wave, tmp_path / "w.skm.zarr")
    assert run("convert-codec", str(src), str(tmp_path / "w.mcap")).returncode == 0
    assert run("convert-codec", str(tmp_path / "w.mcap"), str(tmp_path / "w2.skm.zip")).returncode == 0
    assert run("convert-codec", str(tmp_path / "w2.skm.zip"), str(tmp_path / "lib.skm-lib")).returncode == 0
    back = tmp_path / "w3.skm.zarr"
    res = run("convert-codec", "--library", str(tmp_path / "lib.skm-lib"), wave.id, str(back), "--json")
    assert res.returncode == 0 and json.loads(res.stdout)["to"] == str(back)
    final = read_asset(back, check="full")
    assert final.trajectory.joint_pos.tobytes() == wave.trajectory.joint_pos.tobytes()
    assert final.to_metadata() == wave.to_metadata()
    again = run("convert-codec", str(src), str(tmp_path / "w.mcap"))
    assert again.returncode == 2 and "--force" in again.stderr
    assert run("convert-codec", str(src), str(tmp_path / "w.npz")).returncode == 2


@pytest.mark.slow
def test_bad_files_never_produce_a_traceback(tmp_path):
    cases = {"garbage.skm.zip": b"PK\x03\x04garbage", "empty.mcap": b"", "text.skm.zip": b"hello"}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
    d = tmp_path / "dir.skm.zarr"
    d.mkdir()
    (d / "zarr.json").write_text("[1, 2")
    for path in [*cases, "dir.skm.zarr"]:
        for command in ("validate", "info"):
            res = run(command, str(tmp_path / path))
            assert res.returncode == 1, (command, path, res.stderr)
            assert "Traceback" not in res.stderr
            assert str(tmp_path / path) in (res.stdout + res.stderr)


@pytest.mark.slow
def test_demo_on_generated_clips(tmp_path):
    res = run("demo", "--generated", "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stdout + res.stderr
    assert "generated clips" in res.stdout and "0 invalid" in res.stdout
    lib = Library(tmp_path / "out" / "library.skm-lib")
    assert len(lib) == 5  # three generated skills, the standing bridge asset and the composed sequence
    assert "completed" in res.stdout or "FELL" in res.stdout  # the composed sequence ran in MuJoCo
    assert (tmp_path / "out" / "sequence.rrd").stat().st_size > 1_000_000
    assert (tmp_path / "out" / "catalogue" / "index.html").is_file() and "open the catalogue with" in res.stdout
    assert run("validate", str(tmp_path / "out")).returncode == 0


@pytest.mark.slow
def test_demo_on_real_clips(shared_motions, tmp_path):
    res = run("demo", "--motions", str(shared_motions), "--out", str(tmp_path / "out"), "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["library"]["assets"] >= 5 and not summary["invalid"]  # segments of 4 clips, and standing
    assert {a["dataset"] for a in summary["assets"]} == {"g1_moves", "protomotions_kimodo", "twist2", "asap"}
    assert all(a["fps"] == 30.0 and a["status"] == "admitted" for a in summary["assets"])
    assert summary["composed"]["plan"]["labels"] == ["walk", "squat", "wave", "dance"] or [
        s["label"] for s in summary["composed"]["plan"]["steps"]] == ["walk", "squat", "wave", "dance"]
    assert summary["run"]["success"] is True and summary["run"]["tracker"] == "twist2"
    assert (tmp_path / "out" / "sequence.rrd").exists() and (tmp_path / "out" / "sequence.mcap").exists()
