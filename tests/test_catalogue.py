"""The catalogue's build: cards, quality flags, previews, runs and the site on disk (no browser)."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest
from catalogue_fixtures import FLOATING, QUARANTINED, TRACKED, add_composed, build_library, write_runs

from skillmotion.cli import main
from skillmotion_io.kinematics import kinematics_for
from skillmotion_io.library.store import Library
from skillmotion_io.motion.synthetic import generated_clip
from skillmotion_viewer.catalogue.build import SUMMARY_FILE, build_catalogue, find_runs
from skillmotion_viewer.catalogue.preview import encode_points, preview_points, sample_frames, skeleton_for
from skillmotion_viewer.catalogue.quality import floating, longest_run, quality_flags


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
    lib = build_library(tmp_path_factory.mktemp("cat") / "lib.skm-lib")
    add_composed(lib)
    return lib


@pytest.fixture(scope="module")
def site(library, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site") / "catalogue"
    with Library(library) as lib:
        composed = next(i for i in lib.ids() if i.startswith("composed/"))
    runs = write_runs(tmp_path_factory.mktemp("runs"), composed)
    build_catalogue(library, out, runs={composed: runs}, workers=1)
    return out


def page_data(site: Path) -> dict:
    text = (site / "data.js").read_text().rstrip()
    assert text.startswith("SKM.load(JSON.parse(") and text.endswith("));")
    return json.loads(json.loads(text[len("SKM.load(JSON.parse("):-len("));")]))


def test_one_card_per_asset_with_its_descriptors(library, site):
    doc = page_data(site)
    with Library(library) as lib:
        ids = lib.ids()
    assert [a["id"] for a in doc["assets"]] == ids
    by = {a["id"]: a for a in doc["assets"]}
    squat = by[TRACKED]
    assert (squat["label"], squat["dataset"], squat["source"], squat["status"]) == \
           ("squat", "generated", "synthetic", "admitted")
    assert squat["fps"] == 30.0 and squat["duration"] == pytest.approx(4.0, abs=0.05)
    assert squat["trackers"] == [{"tracker": "twist2", "result": "pass", "mean": 0.0712, "peak": 0.2931,
                                  "exit": 100, "fall": None}]
    broken = by[QUARANTINED]
    assert broken["status"] == "quarantined" and "SKM403" in broken["codes"]
    assert broken["reasons"].startswith("SKM403 trajectory.joint_pos")


def test_composed_asset_carries_its_segment_table_and_runs(site):
    composed = next(a for a in page_data(site)["assets"] if a["source"] == "composed")
    comp = composed["composition"]
    assert comp["plan"] == ["squat", "wave"]
    assert [s["kind"] for s in comp["segments"]][0] == "skill"
    assert comp["segments"][0]["start"] == 0 and comp["segments"][-1]["end"] == composed["frames"]
    b = comp["boundaries"][0]
    assert b["decision"] in ("seam", "bridge", "direct", "hermite", "blend") and b["d"] >= 0
    assert sorted(Path(r).suffix for r in composed["runs"]) == [".mcap", ".rrd"]
    for rel in composed["runs"]:  # links are relative to the site and point at the logs
        assert (site / rel).resolve().is_file()


def test_flags_come_from_the_motion_checks(site):
    by = {a["id"]: a for a in page_data(site)["assets"]}
    assert by[FLOATING]["flags"] == ["floating"]
    assert "0.30" in by[FLOATING]["flag_notes"][0] or "0.29" in by[FLOATING]["flag_notes"][0]
    assert "joint_limit" in by[QUARANTINED]["flags"]  # its knee sits past the limit for the whole clip
    assert by["generated/wave-0"]["flags"] == []


def test_ground_penetration_and_glitch_flags():
    kin = kinematics_for("unitree_g1_29dof")
    asset = generated_clip("wave", seconds=4.0)
    traj = asset.trajectory
    root = np.asarray(traj.root_pos).copy()
    root[:, 2] -= 0.2  # sunk 20 cm into the floor
    root[2:, 0] += 1.0  # and a 1 m jump of the root after frame 1: an edge glitch
    from skillmotion_io.motion.build import rebuild_trajectory

    names = {f.name for f in quality_flags(asset.replace(trajectory=rebuild_trajectory(traj, root_pos=root)), kin)}
    assert {"ground_penetration", "glitch"} <= names
    assert quality_flags(asset, kin) == []


def test_floating_needs_longer_than_a_flight():
    fps = 30.0
    high = np.full(90, 0.2)
    assert floating(high, fps) is not None
    hop = np.zeros(90)
    hop[30:42] = 0.2  # 0.4 s in the air: a jump
    assert floating(hop, fps) is None
    assert longest_run(np.array([0, 1, 1, 0, 1, 1, 1, 0], dtype=bool)) == (3, 4)
    assert longest_run(np.zeros(4, dtype=bool)) == (0, 0)


def test_preview_points_are_forward_kinematics_in_millimetres(site):
    kin = kinematics_for("unitree_g1_29dof")
    skeleton = skeleton_for(kin)
    assert len(skeleton.names) == 18 and all(a != b for a, b in skeleton.bones)
    asset = generated_clip("walk_forward", seconds=4.0)
    points, rate = preview_points(asset, kin, skeleton)
    frames = sample_frames(asset.trajectory.num_frames, asset.trajectory.fps)
    assert rate == 15.0 and points.shape == (len(frames), 18, 3) and frames[-1] == asset.trajectory.num_frames - 1
    states = kin.body_states(kin.qpos(asset.trajectory.joint_names, np.asarray(asset.trajectory.joint_pos)[frames],
                                      np.asarray(asset.trajectory.root_pos)[frames],
                                      asset.trajectory.root_quat_wxyz()[frames]))
    pelvis = states.pos[:, kin.body_names.index("pelvis")]
    np.testing.assert_allclose(points[:, 0], pelvis)
    decoded = np.frombuffer(base64.b64decode(encode_points(points)), dtype="<i2").reshape(points.shape) / 1000.0
    origin = np.array([pelvis[0, 0], pelvis[0, 1], 0.0])
    np.testing.assert_allclose(decoded, points - origin, atol=6e-4)
    assert decoded[-1, 0, 0] > 0.3  # it walked forward
    doc = page_data(site)
    first = doc["assets"][0]
    text = (site / "previews" / f"{first['n']}.js").read_text()
    assert text.startswith(f"SKM.preview({first['n']},")
    assert doc["skeleton"]["points"] == list(skeleton.names)


def test_site_is_static_and_needs_no_network(site):
    html = (site / "index.html").read_text()
    assert 'src="catalogue.js"' in html and 'src="data.js"' in html
    for name in ("index.html", "catalogue.js", "catalogue.css"):
        text = (site / name).read_text()
        assert "http://" not in text and "https://" not in text and "//cdn" not in text
    summary = json.loads((site / SUMMARY_FILE).read_text())
    assert summary["kind"] == "skillmotion-catalogue" and summary["assets"] == len(page_data(site)["assets"])


def test_find_runs_matches_the_runners_names(tmp_path):
    files = write_runs(tmp_path / "runs", "asap/walk#1")
    write_runs(tmp_path / "runs", "asap/walk#10")
    (tmp_path / "runs" / "unrelated.rrd").write_bytes(b"")
    found = find_runs(tmp_path / "runs", ["asap/walk#1", "asap/walk#10", "other"])
    assert found["asap/walk#1"] == sorted(files)
    assert len(found["asap/walk#10"]) == 2 and "other" not in found


def test_cli_json_is_one_document_and_rebuilds_in_place(library, tmp_path, capsys):
    out = tmp_path / "site"
    assert main(["catalogue", str(library), "-o", str(out), "--workers", "1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["assets"] == 10 and doc["url"] is None and doc["by_status"]["quarantined"] == 1
    assert doc["size_bytes"] > 0
    (out / "previews" / "stale.js").write_text("")
    assert main(["catalogue", str(library), "-o", str(out), "--workers", "1"]) == 2
    assert "SKM002" in capsys.readouterr().err  # an existing catalogue is replaced with --force only
    assert main(["catalogue", str(library), "-o", str(out), "--workers", "1", "--json", "--force"]) == 0
    capsys.readouterr()
    assert not (out / "previews" / "stale.js").exists()  # the old site was replaced as a whole


def test_cli_refuses_bad_input_with_one_line(library, tmp_path, capsys):
    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("mine")
    assert main(["catalogue", str(library), "-o", str(foreign), "--force"]) == 2
    err = capsys.readouterr().err
    assert "SKM003" in err and "not a catalogue" in err and len(err.strip().splitlines()) == 1
    assert (foreign / "keep.txt").read_text() == "mine"
    assert main(["catalogue", str(library), "-o", str(library / "site")]) == 2
    assert "inside the library" in capsys.readouterr().err
    assert main(["catalogue", str(tmp_path), "-o", str(tmp_path / "x")]) == 1
    assert "SKM601 not a SkillMotion library" in capsys.readouterr().err
    assert main(["catalogue", str(tmp_path / "missing"), "-o", str(tmp_path / "x")]) == 2
    assert "SKM001" in capsys.readouterr().err
    assert main(["catalogue", str(library), "-o", str(tmp_path / "y"), "--runs", str(tmp_path / "none")]) == 2
    assert "SKM001 no such folder of recorded runs" in capsys.readouterr().err
    assert not (tmp_path / "y").exists()


@pytest.mark.slow
def test_serve_prints_its_address_and_serves_the_site(library, tmp_path):
    import subprocess
    import sys
    import urllib.request

    out = tmp_path / "served"
    proc = subprocess.Popen([sys.executable, "-m", "skillmotion", "catalogue", str(library), "-o", str(out),
                             "--workers", "1", "--serve", "--port", "0"], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = ""
        while "serving the catalogue at" not in line:
            line = proc.stdout.readline()
            assert line, "the command ended before serving"
        url = line.split(" at ", 1)[1].split()[0]
        with urllib.request.urlopen(url + "index.html", timeout=10) as r:
            assert b'src="data.js"' in r.read()
        with urllib.request.urlopen(url + "data.js", timeout=10) as r:
            assert r.read().startswith(b"SKM.load(")
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_the_core_install_builds_the_same_catalogue(library, site, tmp_path):
    """Without MuJoCo (the core install) forward kinematics come from the NumPy reading of the same model:
    the same flags and the same previews."""
    import os
    import subprocess
    import sys

    from test_core_install import SITECUSTOMIZE

    (tmp_path / "sitecustomize.py").write_text(SITECUSTOMIZE)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")]))}
    blocked = subprocess.run([sys.executable, "-c", "import mujoco"], capture_output=True, text=True, env=env)
    assert "No module named 'mujoco'" in blocked.stderr
    out = tmp_path / "core"
    res = subprocess.run([sys.executable, "-m", "skillmotion", "catalogue", str(library), "-o", str(out),
                          "--workers", "1"], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    core, full = page_data(out)["assets"], page_data(site)["assets"]
    assert [a["flags"] for a in core] == [a["flags"] for a in full]
    for a in full:
        assert (out / "previews" / f"{a['n']}.js").read_text() == (site / "previews" / f"{a['n']}.js").read_text()
