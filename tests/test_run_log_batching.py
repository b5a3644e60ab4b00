"""The run logs' batched writing: the MCAP records are the mcap Writer's, batches keep the file's
order and checks, and the Rerun columns built once for many entities are each entity's own."""

from __future__ import annotations

import io
import shutil

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from skillmotion_runner.logs.mcap_log import McapEpisodeLogger, read_episode_mcap
from skillmotion_runner.logs.mcap_stream import McapStream
from skillmotion_runner.logs.rerun_figure import ghost_instances, split_columns
from skillmotion_runner.records import EpisodeHeader, EpisodeRecord, Event, Segment, StepRecord

J, BODIES = 5, ("pelvis", "torso_link", "left_ankle_roll_link")


def _header() -> EpisodeHeader:
    return EpisodeHeader(asset="g1/wave", tracker="pd_replay", seed=1, control_dt=0.02, physics_dt=0.005,
                         joint_names=tuple(f"j{i}" for i in range(J)), body_names=BODIES,
                         segments=(Segment(name="wave", kind="skill", start_frame=0, end_frame=90),),
                         reference_fps=30.0, reference_frames=90)


def _quats(rng: np.random.Generator, *shape: int) -> np.ndarray:
    v = rng.normal(size=(*shape, 4))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _steps(n: int, seed: int = 0, action_dtype: type = np.float64) -> list[StepRecord]:
    rng = np.random.default_rng(seed)
    return [StepRecord(step=i, time=i * 0.02, q=rng.normal(size=J), qd=rng.normal(size=J), target=rng.normal(size=J),
                       action=rng.normal(size=J).astype(action_dtype), torque=rng.normal(size=J),
                       root_pos=rng.normal(size=3), root_quat=_quats(rng), body_pos=rng.normal(size=(3, 3)),
                       body_quat=_quats(rng, 3), contacts=np.array([1.0, 0.0]), ref_frame=i, segment=0,
                       ref_q=rng.normal(size=J), ref_root_pos=rng.normal(size=3), ref_root_quat=_quats(rng))
            for i in range(n)]


def _summary() -> EpisodeRecord:
    return EpisodeRecord(asset="g1/wave", tracker="pd_replay", seed=1, success=True, fall_time=None, fall_cause=None,
                         duration_s=1.0, reference_duration_s=3.0, mean_joint_error=0.03, max_joint_error=0.2,
                         root_drift_m=0.05, torque_mean_abs=4.2, torque_max_abs=60.0, torque_saturation=0.0,
                         seam_dq_max=None)


def test_stream_writes_what_the_mcap_writer_writes():
    """Same records in, same bytes out: header, schemas, channels, metadata, messages, summary, footer."""
    messages = [(2, 5, 0, b'{"e":1}'), (1, 10, 0, b'{"a":1}'), (1, 30, 1, b'{"a":2}'), (2, 20, 1, b"{}")]

    def via_writer() -> bytes:
        f = io.BytesIO()
        w = Writer(f, use_chunking=False, compression=CompressionType.NONE, index_types=IndexType.METADATA)
        w.start(profile="", library="lib")
        for topic in ("/a", "/e"):
            w.register_channel(topic, "json", w.register_schema(topic, "jsonschema", b"{}"))
        w.add_metadata("head", {"k": "v"})
        for ch, t, seq, data in messages:
            w.add_message(ch, t, data, t, seq)
        w.add_metadata("tail", {"x": "1"})
        w.finish()
        return f.getvalue()

    def via_stream() -> bytes:
        f = io.BytesIO()
        s = McapStream(f, profile="", library="lib")
        for topic in ("/a", "/e"):
            s.channel(topic, "json", s.schema(topic, "jsonschema", b"{}"))
        s.metadata("head", {"k": "v"})
        s.messages(messages[:1])
        s.messages(messages[1:])  # batches of any size
        s.metadata("tail", {"x": "1"})
        s.finish()
        return f.getvalue()

    assert via_stream() == via_writer()
    summary = make_reader(io.BytesIO(via_stream())).get_summary()
    assert summary is not None and summary.statistics is not None
    assert dict(summary.statistics.channel_message_counts) == {2: 2, 1: 2}
    assert (summary.statistics.message_start_time, summary.statistics.message_end_time) == (5, 30)


def test_batches_keep_order_bound_and_checks(tmp_path):
    path = tmp_path / "run.mcap"
    steps = _steps(23)
    log = McapEpisodeLogger(path, flush_every=10, foxglove_every=1)
    log.open(_header())
    for r in steps[:7]:
        log.step(r)
        assert log.buffered_steps < 10
    log.event(Event(time=0.14, kind="seam", text="a"))  # writes the 7 held steps first
    assert log.buffered_steps == 0
    killed = tmp_path / "killed.mcap"
    shutil.copyfile(path, killed)
    ep = read_episode_mcap(killed)
    assert [s["step"] for s in ep.steps] == list(range(7)) and ep.events[0]["kind"] == "seam"

    # a record whose action changes dtype starts a new batch and reads back as written
    changed = _steps(23, action_dtype=np.float32)
    for r in [*steps[7:12], *changed[12:15]]:
        log.step(r)
    bad = StepRecord(**{**steps[15].__dict__, "root_quat": np.zeros(3)})
    with pytest.raises(ValueError, match="root_quat"):
        log.step(bad)
    for r in steps[15:]:
        log.step(r)
    log.close(_summary())

    ep = read_episode_mcap(path)
    assert not ep.truncated
    assert [s["step"] for s in ep.steps] == list(range(23))  # the bad record wrote nothing
    assert ep.tf_messages == ep.joint_state_messages == 23
    np.testing.assert_array_equal(np.array(ep.steps[13]["action"], dtype=np.float32), changed[13].action)  # float32 text
    with open(path, "rb") as f:  # messages in step order: step, then its /tf and /joint_states
        topics = [(c.topic, m.sequence) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
    assert topics[:4] == [("/skillmotion/step", 0), ("/tf", 0), ("/joint_states", 0), ("/skillmotion/step", 1)]


def test_split_columns_are_each_entitys_own_columns():
    rng = np.random.default_rng(3)
    B, T = 4, 6
    pos = rng.normal(size=(B, T, 3)).astype(np.float32)
    quat = _quats(rng, B, T).astype(np.float32)
    split = split_columns(rr.Transform3D.columns(translation=pos.reshape(-1, 3), quaternion=quat.reshape(-1, 4)), B, T)
    for b in range(B):
        own = list(rr.Transform3D.columns(translation=pos[b], quaternion=quat[b]))
        assert [str(c.component_descriptor()) for c in split[b]] == [str(c.component_descriptor()) for c in own]
        for mine, theirs in zip(split[b], own):
            a, e = mine.as_arrow_array(), theirs.as_arrow_array()
            assert a.type == e.type and a.equals(e)
            assert a.offset == 0 and a.values.offset == 0  # a copy of the entity's rows, not a view of all
    inst = rng.normal(size=(3, T * 2, 3)).astype(np.float32)
    split = split_columns(rr.InstancePoses3D.columns(translations=inst.reshape(-1, 3)), 3, T, per_row=2)
    own = list(rr.InstancePoses3D.columns(translations=inst[1]).partition([2] * T))
    assert split[1][0].as_arrow_array().equals(own[0].as_arrow_array())
    assert isinstance(split[1][0].as_arrow_array(), pa.ListArray) and len(split[1][0].as_arrow_array()) == T


def test_ghost_instances_over_all_geoms_equal_one_geom_at_a_time():
    rng = np.random.default_rng(4)
    T, G = 7, 5
    args = (rng.normal(size=(T, G, 3)), _quats(rng, T, G), rng.normal(size=(T, G, 3)), _quats(rng, T, G))
    geom_pos, geom_quat = rng.normal(size=(G, 3)), _quats(rng, G)
    t_all, q_all = ghost_instances(*args, geom_pos, geom_quat)
    for g in range(G):
        t, q = ghost_instances(*(a[:, g] for a in args), geom_pos[g], geom_quat[g])
        np.testing.assert_array_equal(t_all[:, g], t)
        np.testing.assert_array_equal(q_all[:, g], q)
    # the ghost drawn at the robot's own pose is the identity instance
    t, q = ghost_instances(args[0], args[1], args[0], args[1], geom_pos, geom_quat)
    np.testing.assert_allclose(t, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(q[..., 3]), 1.0, atol=1e-12)
