"""RerunEpisodeLogger: write a synthetic episode with real G1 kinematics, read the .rrd back."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pytest

from skillmotion_runner.logs.rerun_log import RerunEpisodeLogger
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
from skillmotion_runner.records import EpisodeHeader, EpisodeRecord, Event, Segment, StepRecord

STEPS = 300
CHUNK = 100
DT = 0.02
KNEE = "left_knee_joint"


@dataclass
class Episode:
    path: Path
    header: EpisodeHeader
    records: list[StepRecord]
    ref_body_pos: np.ndarray  # (T, B, 3) FK of the reference pose, body_names order


def _fk(m: mujoco.MjModel, d: mujoco.MjData, qadr: np.ndarray, root_pos: np.ndarray, root_quat: np.ndarray,
        q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d.qpos[:] = m.qpos0
    d.qpos[0:3], d.qpos[3:7] = root_pos, root_quat
    d.qpos[qadr] = q
    mujoco.mj_kinematics(m, d)
    return d.xpos[1:].copy(), d.xquat[1:].copy()


def _header(m: mujoco.MjModel) -> EpisodeHeader:
    joints = tuple(m.joint(j).name for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE)
    bodies = tuple(m.body(b).name for b in range(1, m.nbody))
    return EpisodeHeader(asset="synthetic_wave", tracker="test", seed=0, control_dt=DT, physics_dt=0.005,
                         joint_names=joints, body_names=bodies,
                         segments=(Segment(name="wave", kind="skill", start_frame=0, end_frame=180),),
                         reference_fps=30.0, reference_frames=180)


def _records(m: mujoco.MjModel, header: EpisodeHeader) -> tuple[list[StepRecord], np.ndarray]:
    d = mujoco.MjData(m)
    J = len(header.joint_names)
    qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in header.joint_names])
    phase = np.linspace(0, np.pi, J)
    records, ref_pos_all = [], []
    for k in range(STEPS):
        t = k * DT
        ref_q = 0.4 * np.sin(0.8 * t + phase)
        q = ref_q + 0.05 * np.sin(2.0 * t + 1.0)  # tracks with a small, varying error
        ref_root = np.array([0.3 * t, 0.0, 0.78])
        ref_quat = np.array([np.cos(0.1 * t), 0.0, 0.0, np.sin(0.1 * t)])  # slow yaw
        root = ref_root + np.array([0.02, -0.01, 0.0])
        body_pos, body_quat = _fk(m, d, qadr, root, ref_quat, q)
        ref_body_pos, _ = _fk(m, d, qadr, ref_root, ref_quat, ref_q)
        ref_pos_all.append(ref_body_pos)
        records.append(StepRecord(
            step=k, time=t, q=q, qd=np.zeros(J), target=ref_q, action=np.zeros(J),
            torque=10.0 * np.sin(t + phase), root_pos=root, root_quat=ref_quat,
            body_pos=body_pos, body_quat=body_quat, contacts=np.array([k % 2, 1 - k % 2], dtype=np.float64),
            ref_frame=int(t * 30), segment=0, ref_q=ref_q, ref_root_pos=ref_root, ref_root_quat=ref_quat))
    return records, np.stack(ref_pos_all)


def _summary() -> EpisodeRecord:
    return EpisodeRecord(asset="synthetic_wave", tracker="test", seed=0, success=True, fall_time=None,
                         fall_cause=None, duration_s=STEPS * DT, reference_duration_s=6.0, mean_joint_error=0.03,
                         max_joint_error=0.05, root_drift_m=0.02, torque_mean_abs=6.0, torque_max_abs=10.0,
                         torque_saturation=0.0, seam_dq_max=None)


@pytest.fixture(scope="module")
def episode(tmp_path_factory: pytest.TempPathFactory, model_path: Path) -> Episode:
    m = mujoco.MjModel.from_xml_path(str(model_path))
    header = _header(m)
    records, ref_body_pos = _records(m, header)
    path = tmp_path_factory.mktemp("rrd") / "episode.rrd"
    logger = RerunEpisodeLogger(path, model_path=model_path, chunk_steps=CHUNK)
    logger.open(header)
    for r in records:
        logger.step(r)
        assert logger.buffered_steps < CHUNK  # bounded: a full chunk is sent at once
        if r.step == 150:
            logger.event(Event(time=r.time, kind="seam", text="wave -> wave"))
    logger.close(_summary())
    return Episode(path=path, header=header, records=records, ref_body_pos=ref_body_pos)


def test_file_is_complete_and_has_the_layout(episode: Episode):
    assert episode.path.stat().st_size > 1_000_000  # the meshes alone are megabytes
    paths = rrd_entity_paths(episode.path)
    assert len(episode.header.joint_names) == 29
    assert "/robot/pelvis" in paths
    assert any(p.startswith("/robot/left_knee_link/geom_") for p in paths)
    assert "/reference/left_knee_link" in paths
    assert "/reference/left_knee_link/shape" in paths  # the ghost's tint; its meshes are the robot's
    for p in ("/joints/q/left_knee_joint", "/joints/ref/left_knee_joint", "/metrics/joint_error",
              "/metrics/torque_abs_max", "/contacts/left", "/metrics/segment", "/events", "/summary", "/floor"):
        assert p in paths, p
    assert rrd_has_blueprint(episode.path)


def test_every_step_is_logged_once(episode: Episode):
    counts = rrd_row_counts(episode.path, "step")
    assert counts["/joints/q/left_knee_joint"] == STEPS
    assert counts["/robot/pelvis"] == STEPS
    assert counts["/reference/pelvis"] == STEPS
    assert counts["/events"] == 1


def test_values_round_trip(episode: Episode):
    j = episode.header.joint_names.index(KNEE)
    steps, q = rrd_scalars(episode.path, f"joints/q/{KNEE}")
    assert np.array_equal(steps, np.arange(STEPS))
    written = np.array([r.q[j] for r in episode.records])
    np.testing.assert_allclose(q, written, rtol=0, atol=1e-12)  # scalars are float64

    _, err = rrd_scalars(episode.path, "metrics/joint_error")
    r = episode.records[123]
    assert err[123] == pytest.approx(np.mean(np.abs(r.q - r.ref_q)), abs=1e-12)

    b = episode.header.body_names.index("left_ankle_roll_link")
    steps, t, quat = rrd_transforms(episode.path, "robot/left_ankle_roll_link")
    np.testing.assert_allclose(t[200], episode.records[200].body_pos[b], atol=1e-6)  # float32
    np.testing.assert_allclose(quat[200], episode.records[200].body_quat[b][[1, 2, 3, 0]], atol=1e-6)


def test_ghost_is_forward_kinematics_of_the_reference(episode: Episode):
    b = episode.header.body_names.index("right_wrist_yaw_link")
    _, t, _ = rrd_transforms(episode.path, "reference/right_wrist_yaw_link")
    np.testing.assert_allclose(t, episode.ref_body_pos[:, b], atol=1e-5)
    # and it is not the robot's pose (the robot is offset from the reference)
    assert np.abs(t[-1] - episode.records[-1].body_pos[b]).max() > 1e-2


def test_event_and_summary(episode: Episode):
    steps, texts = rrd_column(episode.path, "events", "TextLog:text", "step")
    _, levels = rrd_column(episode.path, "events", "TextLog:level", "step")
    ns, _ = rrd_column(episode.path, "events", "TextLog:text", "time")
    assert steps.tolist() == [150] and texts == [["seam: wave -> wave"]] and levels == [["INFO"]]
    assert ns.tolist() == [round(150 * DT * 1e9)]
    summary = rrd_static(episode.path, "summary", "TextDocument:text")
    assert "## Result" in summary and "| mean_joint_error | 0.03 |" in summary  # close() replaced open()'s
    assert "| asset | synthetic_wave |" in summary


def test_close_is_safe_without_open_twice_and_midway(tmp_path: Path, episode: Episode, model_path: Path):
    never = RerunEpisodeLogger(tmp_path / "never.rrd", model_path=model_path)
    never.close(_summary())  # never opened: nothing to do
    assert not (tmp_path / "never.rrd").exists()

    path = tmp_path / "short.rrd"
    logger = RerunEpisodeLogger(path, chunk_steps=CHUNK)  # default model: the asset manager's G1
    logger.open(episode.header)
    for r in episode.records[:7]:
        logger.step(r)
    assert logger.buffered_steps == 7
    logger.event(Event(time=0.12, kind="fall", text="pelvis below 0.3 m"))
    assert logger.buffered_steps == 7  # an event does not flush
    logger.close(_summary())
    logger.close(_summary())  # second close is a no-op
    with pytest.raises(RuntimeError, match="closed"):
        logger.step(episode.records[7])
    assert rrd_row_counts(path)["/joints/q/left_knee_joint"] == 7  # the partial chunk was flushed
    _, levels = rrd_column(path, "events", "TextLog:level")
    assert levels == [["ERROR"]]
    assert rrd_row_counts(path)["/reference/pelvis"] == 7


def _sdk_threads() -> int:
    """OS threads of this process that belong to Rerun recording streams (Linux names them)."""
    names = []
    for tid in os.listdir("/proc/self/task"):
        try:
            names.append(Path(f"/proc/self/task/{tid}/comm").read_text())
        except OSError:  # the thread ended while listing
            pass
    return sum(n.startswith(("RecordingStream", "ChunkBatcher")) for n in names)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="thread names are read from /proc")
def test_close_releases_the_sdk_streams(tmp_path: Path, episode: Episode, model_path: Path):
    """A closed logger leaves no recording-stream thread behind (rerun-sdk kept two per episode)."""
    before = _sdk_threads()
    for i in range(3):
        logger = RerunEpisodeLogger(tmp_path / f"{i}.rrd", model_path=model_path, chunk_steps=CHUNK)
        logger.open(episode.header)
        assert _sdk_threads() > before  # the stream's threads exist while it is open
        for r in episode.records[:3]:
            logger.step(r)
        logger.close(_summary())
        assert rrd_has_blueprint(tmp_path / f"{i}.rrd")
    deadline = time.monotonic() + 5.0
    while _sdk_threads() > before and time.monotonic() < deadline:  # threads end as they are joined
        time.sleep(0.05)
    assert _sdk_threads() <= before


MESH = "Mesh3D:vertex_positions"


def _write(path: Path, episode: Episode, model_path: Path, steps: int = 20, **kw) -> Path:
    logger = RerunEpisodeLogger(path, model_path=model_path, chunk_steps=CHUNK, **kw)
    logger.open(episode.header)
    for r in episode.records[:steps]:
        logger.step(r)
    logger.close(_summary())
    return path


@pytest.mark.slow
def test_ghost_reuses_the_robot_meshes(episode: Episode, model_path: Path):
    """Each mesh is in the file once, under /robot; the ghost is its second instance, posed as the reference."""
    from skillmotion_io.rotations import quat_mul, quat_rotate
    from skillmotion_runner.logs.rerun_meshes import load_robot

    robot = load_robot(str(model_path))
    meshes = rrd_component_rows(episode.path, MESH)
    assert len(robot.meshes) == 35 and meshes == {f"/robot/{m.body}/geom_{m.geom}": 1 for m in robot.meshes}
    m = next(g for g in robot.meshes if g.body == "right_wrist_yaw_link")
    entity = f"robot/{m.body}/geom_{m.geom}"
    steps, trans = rrd_column(episode.path, entity, "InstancePoses3D:translations")
    _, quats = rrd_column(episode.path, entity, "InstancePoses3D:quaternions")
    assert np.array_equal(steps, np.arange(STEPS)) and {len(t) for t in trans} == {2}
    b = episode.header.body_names.index(m.body)
    k = 250
    rec = episode.records[k]
    wxyz = lambda xyzw: np.asarray(xyzw, dtype=np.float64)[..., [3, 0, 1, 2]]  # noqa: E731
    # world pose of the ghost's copy = robot body pose, then the geom in its body, then instance 1
    q_geom = quat_mul(rec.body_quat[b], wxyz(m.quat_xyzw))
    p_geom = rec.body_pos[b] + quat_rotate(rec.body_quat[b], m.pos)
    np.testing.assert_allclose(trans[k][0], 0.0, atol=1e-7)  # instance 0: the robot itself
    p_ghost = p_geom + quat_rotate(q_geom, np.asarray(trans[k][1], dtype=np.float64))
    q_ghost = quat_mul(q_geom, wxyz(quats[k][1]))
    # ... equals the reference's body pose (forward kinematics), then the geom in its body
    _, ref_t, ref_q = rrd_transforms(episode.path, f"reference/{m.body}")
    q_ref = wxyz(ref_q[k])
    np.testing.assert_allclose(p_ghost, ref_t[k] + quat_rotate(q_ref, m.pos), atol=1e-5)
    assert abs(abs(np.dot(q_ghost, quat_mul(q_ref, wxyz(m.quat_xyzw)))) - 1.0) < 1e-5
    np.testing.assert_allclose(ref_t[k], episode.ref_body_pos[k, b], atol=1e-5)


@pytest.mark.slow
def test_mesh_detail_and_ghost_options(tmp_path: Path, episode: Episode, model_path: Path):
    sizes = {}
    for detail in ("full", "simplified", "none"):
        path = _write(tmp_path / f"{detail}.rrd", episode, model_path, meshes=detail)
        sizes[detail] = path.stat().st_size
        meshes = rrd_component_rows(path, MESH)
        shapes = rrd_component_rows(path, "Ellipsoids3D:half_sizes")
        assert "/reference/pelvis/shape" in shapes  # the ghost is drawn at every detail
        if detail == "none":
            assert meshes == {} and "/robot/pelvis/shape" in shapes  # no mesh, yet a visible robot
            assert rrd_component_rows(path, "InstancePoses3D:translations") == {}
        else:
            assert len(meshes) == 35 and all(e.startswith("/robot/") for e in meshes)
            assert "/robot/pelvis/shape" not in shapes
    assert sizes["full"] > sizes["simplified"] > sizes["none"], sizes  # a sanity check of what each carries

    bare = _write(tmp_path / "no_ghost.rrd", episode, model_path, ghost=False)
    assert not any(p.startswith("/reference") for p in rrd_entity_paths(bare))
    assert rrd_component_rows(bare, "InstancePoses3D:translations") == {}
    assert len(rrd_component_rows(bare, MESH)) == 35
    assert bare.stat().st_size < sizes["simplified"]
    with pytest.raises(ValueError, match="unknown mesh detail 'fine'"):
        RerunEpisodeLogger(tmp_path / "x.rrd", meshes="fine")


def test_full_meshes_are_the_models_own(model_path: Path):
    from skillmotion_runner.logs.rerun_meshes import load_robot

    full, simplified = load_robot(str(model_path), "full"), load_robot(str(model_path), "simplified")
    assert full.model is simplified.model  # one compiled model for every detail
    verts = {r.detail: sum(len(m.vertices) for m in r.meshes) for r in (full, simplified)}
    assert verts["full"] == sum(int(full.model.mesh_vertnum[full.model.geom_dataid[m.geom]]) for m in full.meshes)
    assert verts["full"] > 3 * verts["simplified"]
    assert load_robot(str(model_path), "none").meshes == ()
