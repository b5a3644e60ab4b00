"""``--json`` prints exactly one JSON document on stdout, for every registered command.

Every command of the ``skillmotion.commands`` entry-point group has at least one case here
(a test fails when a command has none). Each case runs through the CLI entry in process on
small real inputs: a library of two ../shared/motions clips with the standing asset, the
kinematic tracker for executions. stdout is captured at the file-descriptor level, so a
stray print from a worker process or a native library counts too; ``json.loads`` of the
whole of it must succeed (a second document is "Extra data").

``bench`` is exercised with its smallest options: ``sources`` building its own library from
one clip (the path whose inner commands used to print their own JSON; its RL-policy and
generative steps reduced to one rollout and one sample), and ``long-horizon`` on the tiny
library. ``trackers``, ``ablation``, ``ungated`` and ``all`` print through the same final
``--json`` statement and each takes longer, so they are not run here.
"""

from __future__ import annotations

import json
import shutil
from functools import partial
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from skillmotion.cli import main
from skillmotion.pipeline import add_standing, convert_into_library

CLIPS = ("gmt/motions/walk_stand.pkl", "gmt/motions/squat.pkl")
ROLLOUT_SET = {"format": "skillmotion.rollout-set", "version": 1, "policy": "holosoma-loco",
               "rollouts": [{"name": "stand", "seed": 1, "commands": [{"duration_s": 1.5}]}]}


@pytest.fixture(scope="module")
def library(shared_motions, tmp_path_factory) -> Path:
    lib = tmp_path_factory.mktemp("purity") / "lib.skm-lib"
    report = convert_into_library([shared_motions / c for c in CLIPS], lib, workers=1)
    assert not report["failed"] and report["admitted"] + report["repaired"] == len(CLIPS)
    add_standing(lib)
    return lib


@pytest.fixture(scope="module")
def loco_policy() -> None:
    """The holosoma LOCO policy the rollouts run (from the asset manager's cache or PyPI)."""
    from skillmotion_io.core.errors import SkillMotionError
    from skillmotion_runner.jobs import tracker_for

    try:
        tracker_for("holosoma-loco")
    except SkillMotionError as exc:
        pytest.skip(f"holosoma LOCO policy not available: {exc}")


@pytest.fixture(scope="module")
def asset_id(library) -> str:
    from skillmotion_io.library.store import Library

    with Library(library) as lib:
        return next(i for i in lib.ids() if i.startswith("gmt/"))


def one_document(capfd, argv: list[str], code: int = 0) -> object:
    """Run ``skillmotion ARGV``; its stdout must be one JSON document (returned)."""
    capfd.readouterr()
    assert main([str(a) for a in argv]) == code, capfd.readouterr().err[-2000:]
    out = capfd.readouterr().out
    assert out.strip(), f"nothing on stdout for {argv[:2]}"
    return json.loads(out)


COVERED = {"convert", "validate", "info", "library", "convert-codec", "assets", "export", "run", "compose",
           "view", "rollout", "generate", "bench", "demo", "catalogue"}


def test_every_registered_command_has_a_case():
    registered = {ep.name for ep in entry_points(group="skillmotion.commands")}
    assert registered - COVERED == set(), "add a --json case for each new command"


def test_convert_validate_info_convert_codec(shared_motions, library, asset_id, tmp_path, capfd):
    doc = one_document(capfd, ["convert", shared_motions / CLIPS[1], "-o", tmp_path / "c.skm-lib", "--workers", "1",
                               "--json"])
    assert doc["assets"] == 1
    assert all(r["valid"] for r in one_document(capfd, ["validate", library, "--json"]))
    assert one_document(capfd, ["info", library, "--json"])["kind"] == "library"
    assert one_document(capfd, ["info", asset_id, "--library", library, "--json"])["id"] == asset_id
    doc = one_document(capfd, ["convert-codec", f"{library}#{asset_id}", tmp_path / "a.skm.zip", "--json"])
    assert doc["written"]


def test_library_actions(library, asset_id, tmp_path, capfd):
    assert any(r["id"] == asset_id for r in one_document(capfd, ["library", "ls", library, "--json"]))
    assert one_document(capfd, ["library", "show", library, asset_id, "--json"])["id"] == asset_id
    one_document(capfd, ["library", "stats", library, "--json"])
    copy = tmp_path / "copy.skm-lib"
    shutil.copytree(library, copy)
    assert one_document(capfd, ["library", "add-standing", tmp_path / "s.skm-lib", "--json"])["id"]
    assert one_document(capfd, ["library", "rm", copy, asset_id, "--json"])["removed"]
    one_document(capfd, ["library", "compact", copy, "--json"])


def test_assets(twist2_policy, capfd):
    assert one_document(capfd, ["assets", "ls", "--json"])["assets"]
    assert one_document(capfd, ["assets", "fetch", "twist2", "--json"])["fetched"]


def test_export_and_view(library, asset_id, tmp_path, capfd):
    one_document(capfd, ["export", library, "--format", "unitree-csv", "-o", tmp_path / "csv", "--json"])
    one_document(capfd, ["view", asset_id, "--library", library, "--rrd", tmp_path / "v.rrd", "--json"])


def test_run_batch_and_single_with_logs(library, asset_id, tmp_path, capfd):
    records = one_document(capfd, ["run", library, "--tracker", "kinematic", "--log", "none", "--workers", "1",
                                   "--json"])
    assert len(records) == 3 and all(r["success"] for r in records)
    rrd, mcap = tmp_path / "r.rrd", tmp_path / "r.mcap"
    [record] = one_document(capfd, ["run", asset_id, "--library", library, "--tracker", "kinematic", "--rrd", rrd,
                                    "--mcap", mcap, "--json"])
    assert record["success"] and rrd.stat().st_size > 0 and mcap.stat().st_size > 0


def test_compose_and_compose_run(library, tmp_path, capfd):
    doc = one_document(capfd, ["compose", "--plan", "walk,squat", "-L", library, "-o", tmp_path / "seq.skm.zip",
                               "--json"])
    assert doc["plan"]["labels"] == ["walk", "squat"] and "run" not in doc
    rrd, mcap = tmp_path / "seq.rrd", tmp_path / "seq.mcap"
    doc = one_document(capfd, ["compose", "walk, then squat", "-L", library, "--run", "--tracker", "kinematic",
                               "--rrd", rrd, "--mcap", mcap, "--json"])
    assert doc["asset"] == "composed/choreo/walk+squat" and doc["output"] is None
    assert doc["run"]["asset"] == doc["asset"] and doc["run"]["success"]
    assert doc["run"]["logs"] == {"rrd": str(rrd), "mcap": str(mcap)} and rrd.exists() and mcap.exists()


def test_rollout(loco_policy, tmp_path, capfd):
    assert one_document(capfd, ["rollout", "-o", tmp_path / "rl.skm-lib", "--list", "--json"])["rollouts"]
    rollout_set = tmp_path / "set.json"
    rollout_set.write_text(json.dumps(ROLLOUT_SET))
    doc = one_document(capfd, ["rollout", "-o", tmp_path / "rl.skm-lib", "--set", rollout_set, "--json"])
    assert doc["rollouts"] == 1


def test_generate(tmp_path, capfd):
    labels = one_document(capfd, ["generate", "-o", tmp_path / "g.skm-lib", "--list-labels", "--json"])["labels"]
    doc = one_document(capfd, ["generate", "-o", tmp_path / "g.skm-lib", "--labels", labels[0], "--per-label", "1",
                               "--json"])
    assert doc["motions"] == 1


@pytest.mark.slow
def test_bench_sources_building_its_library(shared_motions, twist2_policy, loco_policy, tmp_path, capfd,
                                            monkeypatch):
    """The benchmark library built by ``bench`` itself (convert with the physical gate, standing,
    rollouts, samples), reduced to one clip, one rollout and one sample."""
    import skillmotion.pipeline as pipeline
    motions = tmp_path / "motions"
    motions.mkdir()
    shutil.copy(shared_motions / CLIPS[1], motions)
    rollout_set = tmp_path / "set.json"
    rollout_set.write_text(json.dumps(ROLLOUT_SET))
    _, generative = pipeline._sources()
    label = generative.load_diffusion(None).labels[0]
    monkeypatch.setattr(pipeline, "add_rollouts", partial(pipeline.add_rollouts, rollout_set=rollout_set))
    monkeypatch.setattr(pipeline, "add_generated", partial(pipeline.add_generated, labels=[label], per_label=1))
    doc = one_document(capfd, ["bench", "sources", "--motions", motions, "--out", tmp_path / "out", "--results",
                               tmp_path / "results", "--subset", "1", "--tracker", "kinematic", "--workers", "1",
                               "--json"])
    rows = {r["source"]: r for r in doc["sources"]["rows"]}
    assert rows["motion_library"]["imported"] >= 1 and rows["rl_policy"]["imported"] == 1
    assert rows["generative"]["imported"] == 1
    lib = tmp_path / "out" / "library.skm-lib"
    assert all((lib / f"{name}_report.json").is_file() for name in ("convert", "rollout", "generate"))


@pytest.mark.slow
def test_bench_long_horizon_on_a_tiny_library(library, tmp_path, capfd):
    doc = one_document(capfd, ["bench", "long-horizon", "--library", library, "--manifest", tmp_path / "m.json",
                               "--lengths", "2", "--limit", "1", "--tracker", "kinematic", "--workers", "1",
                               "--out", tmp_path / "out", "--results", tmp_path / "results", "--json"])
    assert doc["long-horizon"]["meta"]["tasks"] == 1


@pytest.mark.slow
def test_demo(shared_motions, twist2_policy, tmp_path, capfd):
    summary = one_document(capfd, ["demo", "--motions", shared_motions, "--out", tmp_path / "demo", "--json"])
    assert summary["run"]["tracker"] == "twist2" and summary["composed"]["asset"].startswith("composed/")
    assert summary["catalogue"]["kind"] == "skillmotion-catalogue"


def test_catalogue(library, tmp_path, capfd):
    doc = one_document(capfd, ["catalogue", library, "-o", tmp_path / "site", "--workers", "1", "--json"])
    assert doc["assets"] == doc["previews"] > 0 and doc["url"] is None
