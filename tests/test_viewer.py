"""``skillmotion view``: every kind of PATH to an .rrd read back against its source, and real pictures.

The recordings are read with ``rerun.chunk.RrdReader`` (the helpers of skillmotion_runner.logs.rerun_log);
the pictures come from Rerun's own viewer, headless (software Vulkan where there is no GPU),
and are skipped with the viewer's reason where it cannot start.
"""

from __future__ import annotations

import io
import json
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from skillmotion_io.cli.main import main
from skillmotion_io.codecs import write_asset
from skillmotion_io.library.store import Library
from skillmotion_io.motion.synthetic import generated_clip
from skillmotion_runner.logs.mcap_log import read_episode_mcap
from skillmotion_runner.logs.testing import (
    rrd_column,
    rrd_component_rows,
    rrd_entity_paths,
    rrd_has_blueprint,
    rrd_row_counts,
    rrd_scalars,
    rrd_static,
    rrd_transforms,
)

KNEE = "left_knee_joint"
CREATED = "2026-01-01T00:00:00Z"


def view(capsys: pytest.CaptureFixture, *args: str) -> dict:
    """Run the command in this process (the robot's meshes stay cached) and return its --json."""
    capsys.readouterr()
    code = main(["view", *args, "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def ns(seconds: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(seconds) * 1e9).astype(np.int64)


def same_rotation(a_xyzw: np.ndarray, b_xyzw: np.ndarray) -> bool:
    return bool(np.all(np.abs(np.abs(np.sum(a_xyzw * b_xyzw, axis=-1)) - 1.0) < 1e-5))


@pytest.fixture(scope="module")
def squat(model_path, tmp_path_factory) -> tuple[Path, object]:
    asset = generated_clip("squat", seconds=3.0, seed=1, created=CREATED)
    path = tmp_path_factory.mktemp("squat") / "squat.skm.zip"
    write_asset(asset, path)
    return path, asset


def test_asset_file_default_output_and_values(squat, model_path, capsys, tmp_path, monkeypatch):
    path, asset = squat
    monkeypatch.chdir(tmp_path)
    out = view(capsys, str(path))  # default output: PATH's stem + .rrd in the current directory
    rrd = tmp_path / "squat.rrd"
    traj = asset.trajectory
    T = traj.num_frames
    assert out["rrd"] == str(rrd) and rrd.is_file()
    assert out["sources"][0]["kind"] == "asset" and out["sources"][0]["frames"] == T
    paths = rrd_entity_paths(rrd)
    assert out["entities"] == len(paths)
    for p in ("/robot/pelvis", "/joints/q/left_knee_joint", "/root/height", "/root/velocity/x", "/root/speed",
              "/contacts/left", "/contacts/confidence/right", "/contacts/feet", "/root/path", "/summary", "/floor"):
        assert p in paths, p
    assert sum(p.startswith("/robot/") and "/geom_" in p for p in paths) >= 30  # the real meshes
    assert rrd_has_blueprint(rrd)

    k = traj.joint_names.index(KNEE)
    frames, q = rrd_scalars(rrd, f"joints/q/{KNEE}", index="frame")
    assert np.array_equal(frames, np.arange(T))
    np.testing.assert_allclose(q, traj.joint_pos[:, k], atol=1e-6)
    times, _ = rrd_scalars(rrd, f"joints/q/{KNEE}", index="time")
    assert np.array_equal(times, ns(np.arange(T) / traj.fps))
    _, h = rrd_scalars(rrd, "root/height", index="frame")
    np.testing.assert_allclose(h, traj.root_pos[:, 2], atol=1e-6)
    _, conf = rrd_scalars(rrd, "contacts/confidence/left", index="frame")
    np.testing.assert_allclose(conf, traj.contact_confidence[:, 0], atol=1e-6)

    _, t, quat = rrd_transforms(rrd, "robot/pelvis", index="frame")
    np.testing.assert_allclose(t, traj.root_pos, atol=1e-5)  # float32 translations
    assert same_rotation(quat, traj.root_quat_wxyz()[:, [1, 2, 3, 0]])

    # a body down the chain is the model's own forward kinematics of the frame
    m = mujoco.MjModel.from_xml_path(str(model_path))
    d = mujoco.MjData(m)
    f = int(np.argmin(traj.root_pos[:, 2]))
    d.qpos[:3], d.qpos[3:7] = traj.root_pos[f], traj.root_quat_wxyz()[f]
    for j, name in enumerate(traj.joint_names):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = traj.joint_pos[f, j]
    mujoco.mj_kinematics(m, d)
    _, ankle, _ = rrd_transforms(rrd, "robot/left_ankle_roll_link", index="frame")
    np.testing.assert_allclose(ankle[f], d.xpos[m.body("left_ankle_roll_link").id], atol=1e-5)
    assert f"| id | {asset.id} |" in rrd_static(rrd, "summary", "TextDocument:text")


def test_asset_mcap_is_an_asset_not_a_run(capsys, tmp_path, model_path):
    asset = generated_clip("wave", seconds=2.0, seed=1, created=CREATED)
    write_asset(asset, tmp_path / "wave.mcap")
    out = view(capsys, str(tmp_path / "wave.mcap"), "--rrd", str(tmp_path / "wave.rrd"))
    assert out["sources"][0]["kind"] == "asset"
    assert "/reference/pelvis" not in rrd_entity_paths(tmp_path / "wave.rrd")


def test_library_entry_by_hash_and_by_id(capsys, tmp_path, model_path):
    wave = generated_clip("wave", seconds=2.0, seed=3, created=CREATED)
    walk = generated_clip("walk_forward", seconds=2.0, seed=4, created=CREATED)
    lib = tmp_path / "lib.skm-lib"
    with Library(lib, mode="a") as store:
        store.add_many([wave, walk])
    j = wave.trajectory.joint_names.index("right_shoulder_roll_joint")
    for i, args in enumerate(([f"{lib}#{wave.id}"], [wave.id, "--library", str(lib)])):
        rrd = tmp_path / f"entry{i}.rrd"  # a new file each time: an existing one is replaced only with --force
        out = view(capsys, *args, "--rrd", str(rrd))
        assert out["sources"][0]["name"] == wave.id
        _, q = rrd_scalars(rrd, "joints/q/right_shoulder_roll_joint", index="frame")
        np.testing.assert_allclose(q, wave.trajectory.joint_pos[:, j], atol=1e-6)


def test_composed_sequence_segments_and_boundaries(capsys, tmp_path, model_path):
    from skillmotion_composer.api import compose_labels
    from skillmotion_composer.config import DEFAULT_CONFIG
    from skillmotion_composer.library_source import SkillSource
    from skillmotion_io.ingest.admission import admit
    from skillmotion_io.motion.standing import make_standing_asset

    lib = tmp_path / "lib.skm-lib"
    clips = [generated_clip("walk_forward", seconds=3.0, seed=2, created=CREATED),
             generated_clip("squat", seconds=3.0, seed=1, created=CREATED), make_standing_asset()]
    with Library(lib, mode="a") as store:
        store.add_many([admit(a, motion=True) for a in clips])
    with Library(lib) as store:
        source = SkillSource.from_library(store, {"walk forward", "squat"})
        # a tiny delta makes the larger of these smooth joins a bridge: every segment kind but blend
        composed = compose_labels(["walk forward", "squat", "walk forward"], source,
                                  config=replace(DEFAULT_CONFIG, delta=1e-4)).asset
    write_asset(composed, tmp_path / "seq.skm.zip")
    comp = composed.semantic.provenance.composition
    rrd = tmp_path / "seq.rrd"
    out = view(capsys, str(tmp_path / "seq.skm.zip"), "--rrd", str(rrd))
    assert out["sources"][0]["kind"] == "composed"
    T = composed.trajectory.num_frames
    paths = rrd_entity_paths(rrd)
    kinds = {s.kind for s in comp.segments}
    assert {"skill", "seam"} <= kinds
    for kind in kinds:
        frames, band = rrd_scalars(rrd, f"segments/kind/{kind}", index="frame")
        expected = np.zeros(T)
        for s in comp.segments:
            if s.kind == kind:
                expected[s.start_frame:s.end_frame] = 1
        assert np.array_equal(frames, np.arange(T)) and np.array_equal(band, expected), kind
    starts, texts = rrd_column(rrd, "segments/log", "TextLog:text", "frame")
    assert starts.tolist() == [s.start_frame for s in comp.segments]
    assert [t[0].split(":")[0] for t in texts] == [s.kind for s in comp.segments]
    assert "/segments/path" in paths and "/boundaries/delta" in paths

    skills = [s for s in comp.segments if s.kind == "skill"]
    at, d = rrd_scalars(rrd, "boundaries/d", index="frame")
    assert at.tolist() == [skills[b.index].end_frame for b in comp.boundaries]
    np.testing.assert_allclose(d, [b.d for b in comp.boundaries], rtol=1e-12)
    _, logs = rrd_column(rrd, "boundaries/log", "TextLog:text", "frame")
    for b, text in zip(comp.boundaries, logs):
        assert f"→ {b.decision}" in text[0] and b.from_asset in text[0]
    assert "## Boundaries" in rrd_static(rrd, "summary", "TextDocument:text")


@pytest.fixture(scope="module")
def runs(squat, model_path, tmp_path_factory) -> dict[str, Path]:
    """Two real runs of the runner on a generated walk: PD falls, the kinematic tracker cannot."""
    from skillmotion_runner.jobs import RunJob, run_job

    root = tmp_path_factory.mktemp("runs")
    asset = root / "walk.skm.zip"
    write_asset(generated_clip("walk_forward", seconds=3.0, seed=2, created=CREATED), asset)
    out = {}
    for tracker in ("pd", "kinematic"):
        out[tracker] = root / f"{tracker}.mcap"
        run_job(RunJob(asset=str(asset), tracker=tracker, mcap=str(out[tracker])))
    return out


def test_run_log_robot_ghost_errors_and_fall(runs, capsys, tmp_path):
    rrd = tmp_path / "run.rrd"
    out = view(capsys, str(runs["pd"]), "--rrd", str(rrd))
    ep = read_episode_mcap(runs["pd"])
    N = len(ep.steps)
    assert out["sources"][0]["kind"] == "run" and out["sources"][0]["frames"] == N
    assert ep.summary is not None and not ep.summary["success"]  # the PD baseline falls on this walk
    paths = rrd_entity_paths(rrd)
    for p in ("/robot/pelvis", "/reference/pelvis", "/joints/ref/left_knee_joint", "/joints/torque/left_knee_joint",
              "/metrics/joint_error", "/metrics/root_error_m", "/root/ref_height", "/events", "/events/fall"):
        assert p in paths, p
    meshes = rrd_component_rows(rrd, "Mesh3D:vertex_positions")
    assert len(meshes) == 35 and all(e.startswith("/robot/") for e in meshes)  # one copy: the ghost instances it
    _, instances = rrd_column(rrd, next(iter(meshes)), "InstancePoses3D:translations")
    assert len(instances) == N and {len(i) for i in instances} == {2}  # robot and ghost, every step
    assert "/reference/left_knee_link/shape" in paths  # the ghost's tint
    assert rrd_row_counts(rrd, "step")["/robot/pelvis"] == N

    steps = np.array([s["step"] for s in ep.steps])
    q = np.array([s["q"] for s in ep.steps])
    ref_q = np.array([s["ref_q"] for s in ep.steps])
    k = ep.header["joint_names"].index(KNEE)
    ids, got = rrd_scalars(rrd, f"joints/q/{KNEE}")
    assert np.array_equal(ids, steps)
    np.testing.assert_allclose(got, q[:, k], atol=1e-12)
    _, err = rrd_scalars(rrd, "metrics/joint_error")
    np.testing.assert_allclose(err, np.abs(q - ref_q).mean(axis=1), atol=1e-12)
    _, torque = rrd_scalars(rrd, f"joints/torque/{KNEE}")
    np.testing.assert_allclose(torque, [s["torque"][k] for s in ep.steps], atol=1e-12)
    _, t, _ = rrd_transforms(rrd, "robot/pelvis")
    np.testing.assert_allclose(t, [s["root_pos"] for s in ep.steps], atol=1e-5)
    _, t, _ = rrd_transforms(rrd, "reference/pelvis")
    np.testing.assert_allclose(t, [s["ref_root_pos"] for s in ep.steps], atol=1e-5)

    fall = next(e for e in ep.events if e["kind"] == "fall")
    times, texts = rrd_column(rrd, "events", "TextLog:text", "time")
    _, levels = rrd_column(rrd, "events", "TextLog:level", "time")
    i = [t[0].split(":")[0] for t in texts].index("fall")
    assert times[i] == ns(fall["time"]) and levels[i] == ["ERROR"]
    assert rrd_column(rrd, "events/fall", "Points3D:positions", "time")[0].tolist() == [ns(fall["time"])]
    assert "**FELL** at" in rrd_static(rrd, "summary", "TextDocument:text")


def test_run_log_cut_short_still_views(runs, capsys, tmp_path):
    """A killed run leaves a cut MCAP: the viewer shows what is there and says the run did not close."""
    data = runs["pd"].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    out = view(capsys, str(cut), "--rrd", str(tmp_path / "cut.rrd"))
    ep = read_episode_mcap(cut)
    assert ep.truncated and 0 < out["sources"][0]["frames"] == len(ep.steps)
    assert "did not close" in rrd_static(tmp_path / "cut.rrd", "summary", "TextDocument:text")


def test_compare_two_runs_side_by_side(runs, capsys, tmp_path):
    rrd = tmp_path / "cmp.rrd"
    out = view(capsys, str(runs["pd"]), "--compare", str(runs["kinematic"]), "--rrd", str(rrd))
    assert [s["prefix"] for s in out["sources"]] == ["a", "b"]
    paths = rrd_entity_paths(rrd)
    for side in ("a", "b"):
        for p in ("robot/pelvis", "reference/pelvis", f"joints/q/{KNEE}", "metrics/joint_error", "summary"):
            assert f"/{side}/{p}" in paths
    offset = rrd_static(rrd, "b", "Transform3D:translation")
    np.testing.assert_allclose(offset, [0.0, 1.5, 0.0])  # b stands beside a, not on it
    kin = read_episode_mcap(runs["kinematic"])
    _, q = rrd_scalars(rrd, f"b/joints/q/{KNEE}")
    k = kin.header["joint_names"].index(KNEE)
    np.testing.assert_allclose(q, [s["q"][k] for s in kin.steps], atol=1e-12)
    assert rrd_has_blueprint(rrd)


@pytest.mark.shared
def test_real_clip_values(shared_motions, capsys, tmp_path, model_path):
    from skillmotion_io.ingest.convert_job import SourceFile, convert_file

    src = shared_motions / "twist2/example_motions/0807_yanjie_walk_008.pkl"
    asset = convert_file(SourceFile(path=src, dataset="twist2", licence=None, explicit=True)).assets[0]
    write_asset(asset, tmp_path / "walk.skm.zip")
    view(capsys, str(tmp_path / "walk.skm.zip"), "--rrd", str(tmp_path / "walk.rrd"))
    traj = asset.trajectory
    _, q = rrd_scalars(tmp_path / "walk.rrd", "joints/q/right_knee_joint", index="frame")
    np.testing.assert_allclose(q, traj.joint_pos[:, traj.joint_names.index("right_knee_joint")], atol=1e-6)
    _, t, _ = rrd_transforms(tmp_path / "walk.rrd", "robot/pelvis", index="frame")
    np.testing.assert_allclose(t, traj.root_pos, atol=1e-5)


@pytest.mark.parametrize("args, message", [
    (["{lib}"], "name one as LIB#ID"),
    (["{squat}", "--frame", "3"], "go with --screenshot"),
    (["{squat}", "--screenshot", "x.jpg"], "PNG"),
    (["{squat}", "--screenshot", "x.png", "--frame", "999"], "outside"),
    (["nope.skm.zip"], "no such file"),
    (["{rrd}"], "already a Rerun recording"),
    (["{squat}", "--window-size", "big"], "WIDTHxHEIGHT"),
])
def test_usage_errors_are_one_line(args, message, squat, capsys, tmp_path):
    lib = tmp_path / "lib.skm-lib"
    with Library(lib, mode="a") as store:
        store.add_many([generated_clip("wave", seconds=1.0, created=CREATED)])
    (tmp_path / "old.rrd").write_bytes(b"")
    argv = [a.format(lib=lib, squat=squat[0], rrd=tmp_path / "old.rrd") for a in args]
    capsys.readouterr()
    assert main(["view", *argv, "--rrd", str(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_screenshot_writes_its_png_and_nothing_else(squat, capsys, tmp_path, monkeypatch):
    """The recording a screenshot renders from lives in a temporary directory that is removed afterwards.

    Where the headless viewer cannot start, the command fails with SKM902 and must still leave nothing.
    """
    import tempfile

    path, _ = squat
    cwd, scratch = tmp_path / "cwd", tmp_path / "scratch"
    cwd.mkdir()
    scratch.mkdir()
    monkeypatch.chdir(cwd)
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    capsys.readouterr()
    code = main(["view", str(path), "--screenshot", "shot.png", "--scene-only", "--window-size", "400x300", "--json"])
    out = capsys.readouterr()
    assert not list(scratch.iterdir())  # the temporary recording and its directory are gone
    if code == 0:
        doc = json.loads(out.out)
        assert doc["rrd"] is None and doc["screenshot"]["png"] == "shot.png"
        assert sorted(p.name for p in cwd.iterdir()) == ["shot.png"]
    else:
        assert code == 1 and "SKM902" in out.err and "Traceback" not in out.err, out.err
        assert not list(cwd.iterdir())
    assert main(["view", str(path), "--json"]) == 0  # plain view: the recording where its help says
    assert json.loads(capsys.readouterr().out)["rrd"] == str(cwd / "squat.rrd")
    assert sorted(p.name for p in cwd.iterdir()) == (["shot.png", "squat.rrd"] if code == 0 else ["squat.rrd"])


# -- pictures --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def headless_viewer() -> None:
    """Skip the picture tests, with the viewer's own reason, where it cannot start (no Vulkan)."""
    from skillmotion_viewer.screenshot import HeadlessViewer, ScreenshotUnavailable

    try:
        with HeadlessViewer(timeout_s=30) as v:
            v.probe()
    except ScreenshotUnavailable as exc:
        pytest.skip(f"headless Rerun viewer unavailable (install mesa-vulkan-drivers libvulkan1): {exc.message}")


def _pixels(path: Path) -> np.ndarray:
    from PIL import Image  # a dependency of rerun-sdk

    return np.asarray(Image.open(io.BytesIO(path.read_bytes())).convert("RGB"), dtype=np.float64)


def test_screenshots_show_the_robot_and_differ_by_frame(squat, headless_viewer, capsys, tmp_path):
    path, asset = squat
    deepest = int(np.argmax(asset.trajectory.joint_pos[:, asset.trajectory.joint_names.index(KNEE)]))
    assert deepest > 10
    shots = {}
    for frame in (0, deepest):
        png = tmp_path / f"squat_{frame}.png"
        out = view(capsys, str(path), "--rrd", str(tmp_path / f"squat_{frame}.rrd"), "--screenshot", str(png),
                   "--frame", str(frame), "--scene-only", "--window-size", "800x600")
        sh = out["screenshot"]
        assert sh["frame"] == frame and sh["time_s"] == pytest.approx(frame / asset.trajectory.fps)
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and sh["view"] == "Scene"
        shots[frame] = _pixels(png)
    img = shots[0]
    h, w, _ = img.shape
    assert (w, h) == (out["screenshot"]["width"], out["screenshot"]["height"]) and w > 300 and h > 200
    # the camera looks at the robot's waist: its pixels fill the centre, the corners are background
    centre = img[int(0.15 * h):int(0.85 * h), int(0.35 * w):int(0.65 * w)]
    corner = img[: int(0.1 * h), : int(0.1 * w)].reshape(-1, 3)
    background = np.median(corner, axis=0)
    assert np.abs(corner - background).max() < 30  # a uniform corner: the background
    differs = np.abs(centre - background).max(axis=2) > 40
    assert differs.mean() > 0.15, f"only {differs.mean():.1%} of the centre differs from the background"
    # the deepest frame of the squat is another picture: knees bent, pelvis lower
    change = np.abs(shots[0] - shots[deepest]).max(axis=2) > 40
    assert change.mean() > 0.01, f"frames 0 and {deepest} look the same ({change.mean():.2%} of pixels differ)"
