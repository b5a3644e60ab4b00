"""``--meshes`` end to end: the option reaches the episode logger and the viewer, and what each detail writes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from skillmotion_io.cli.main import main
from skillmotion_io.codecs import write_asset
from skillmotion_io.motion.synthetic import generated_clip
from skillmotion_runner.jobs import RunJob
from skillmotion_runner.logs.rerun_log import DEFAULT_MESHES, MESH_DETAILS
from skillmotion_runner.logs.testing import rrd_component_rows, rrd_entity_paths

MESH = "Mesh3D:vertex_positions"
SHAPE = "Ellipsoids3D:half_sizes"


@pytest.fixture(scope="module")
def walk(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("meshes") / "walk.skm.zip"
    write_asset(generated_clip("walk_forward", seconds=1.0, seed=3, created="2026-01-01T00:00:00Z"), path)
    return path


def _cli(capsys: pytest.CaptureFixture, *args: str):
    capsys.readouterr()
    code = main([*args, "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def test_the_default_is_what_recordings_carried(model_path):
    assert RunJob(asset="x").meshes == DEFAULT_MESHES == "simplified" and MESH_DETAILS == ("full", "simplified", "none")


def test_run_meshes_reaches_the_logger(walk, tmp_path, capsys, model_path):
    rows = {}
    for detail in ("simplified", "none"):
        rrd = tmp_path / f"{detail}.rrd"
        _cli(capsys, "run", str(walk), "--tracker", "kinematic", "--rrd", str(rrd), "--meshes", detail)
        rows[detail] = rrd_component_rows(rrd, MESH)
        shapes = rrd_component_rows(rrd, SHAPE)
        assert "/reference/pelvis/shape" in shapes  # the ghost is drawn either way
        assert ("/robot/pelvis/shape" in shapes) == (detail == "none")
    assert rows["none"] == {}  # no mesh written
    assert len(rows["simplified"]) == 35 and set(rows["simplified"].values()) == {1}  # each mesh once


def test_run_rejects_an_unknown_detail(walk, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", str(walk), "--meshes", "fine"])
    assert exc.value.code == 2 and "invalid choice: 'fine'" in capsys.readouterr().err


@pytest.mark.slow
def test_view_meshes_and_the_run_ghost(walk, tmp_path, capsys, model_path):
    mcap = tmp_path / "walk.mcap"
    _cli(capsys, "run", str(walk), "--tracker", "kinematic", "--mcap", str(mcap))
    sizes = {}
    for detail in MESH_DETAILS:
        rrd = tmp_path / f"view_{detail}.rrd"
        out = _cli(capsys, "view", str(mcap), "--rrd", str(rrd), "--meshes", detail)
        assert out["meshes"] == detail
        meshes = rrd_component_rows(rrd, MESH)
        assert not any(e.startswith("/reference") for e in meshes)  # the replayed ghost reuses the robot's
        assert (len(meshes) == 0) == (detail == "none")
        assert "/reference/pelvis" in rrd_entity_paths(rrd)
        sizes[detail] = rrd.stat().st_size
    assert sizes["full"] > sizes["simplified"] > sizes["none"], sizes
