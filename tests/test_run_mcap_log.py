from __future__ import annotations

import shutil

import jsonschema
import numpy as np
import orjson
import pytest
from mcap.reader import make_reader

from skillmotion_runner.logs.mcap_log import (
    EVENTS_TOPIC,
    JOINT_STATES_TOPIC,
    STEP_TOPIC,
    TF_TOPIC,
    McapEpisodeLogger,
    read_episode_mcap,
)
from skillmotion_runner.records import (
    EpisodeHeader,
    EpisodeRecord,
    Event,
    Segment,
    SegmentOutcome,
    StepRecord,
)

J = 29
BODIES = ("pelvis", "torso_link", "left_ankle_roll_link")


@pytest.fixture
def header() -> EpisodeHeader:
    return EpisodeHeader(
        asset="g1/wave_001",
        tracker="pd_replay",
        seed=7,
        control_dt=0.02,
        physics_dt=0.005,
        joint_names=tuple(f"j{i}" for i in range(J)),
        body_names=BODIES,
        segments=(Segment(name="wave", kind="skill", start_frame=0, end_frame=90),),
        reference_fps=30.0,
        reference_frames=90,
    )


def make_steps(n: int, seed: int = 0) -> list[StepRecord]:
    rng = np.random.default_rng(seed)
    B = len(BODIES)

    def quats(*shape: int) -> np.ndarray:
        v = rng.normal(size=(*shape, 4))
        return v / np.linalg.norm(v, axis=-1, keepdims=True)

    return [
        StepRecord(
            step=i,
            time=i * 0.02,
            q=rng.normal(size=J),
            qd=rng.normal(size=J),
            target=rng.normal(size=J),
            action=rng.normal(size=J).astype(np.float32),
            torque=rng.normal(size=J) * 10,
            root_pos=rng.normal(size=3),
            root_quat=quats(),
            body_pos=rng.normal(size=(B, 3)),
            body_quat=quats(B),
            contacts=rng.integers(0, 2, size=2).astype(np.float64),
            ref_frame=np.int64(i * 3 // 2),
            segment=0,
            ref_q=rng.normal(size=J),
            ref_root_pos=rng.normal(size=3),
            ref_root_quat=quats(),
        )
        for i in range(n)
    ]


def summary(success: bool = True) -> EpisodeRecord:
    return EpisodeRecord(
        asset="g1/wave_001",
        tracker="pd_replay",
        seed=7,
        success=success,
        fall_time=None,
        fall_cause=None,
        duration_s=2.4,
        reference_duration_s=3.0,
        mean_joint_error=0.031,
        max_joint_error=0.2,
        root_drift_m=0.05,
        torque_mean_abs=4.2,
        torque_max_abs=60.0,
        torque_saturation=0.001,
        seam_dq_max=None,
        segments=(SegmentOutcome(name="wave", kind="skill", completed=True, mean_joint_error=0.031),),
        events=(Event(time=0.0, kind="segment_start", text="wave"),),
        wall_s=1.5,
        logs={"mcap": "run.mcap"},
    )


EVENTS = [Event(time=0.0, kind="segment_start", text="wave"), Event(time=1.0, kind="seam", text="wave->idle")]


def write_episode(path, header: EpisodeHeader, steps: list[StepRecord]) -> None:
    log = McapEpisodeLogger(path, foxglove_every=1)
    log.open(header)
    log.event(EVENTS[0])
    for r in steps:
        log.step(r)
        if r.step == 20:
            log.event(EVENTS[1])
    log.close(summary())


def assert_steps_match(read: list[dict], written: list[StepRecord]) -> None:
    """Every recovered step is the written one with the same index: a prefix, nothing garbled."""
    assert [s["step"] for s in read] == list(range(len(read)))
    for s in read:
        w = written[s["step"]]
        for key in ("q", "qd", "target", "action", "torque", "root_pos", "root_quat", "ref_q"):
            np.testing.assert_allclose(s[key], getattr(w, key), rtol=0, atol=1e-6)
        assert s["time"] == pytest.approx(w.time)


def test_round_trip(tmp_path, header):
    path = tmp_path / "run.mcap"
    steps = make_steps(120)
    write_episode(path, header, steps)

    ep = read_episode_mcap(path)
    assert not ep.truncated
    assert len(ep.steps) == 120
    assert np.allclose(ep.steps[37]["q"], steps[37].q)
    assert ep.steps[37]["ref_frame"] == 55 and isinstance(ep.steps[37]["ref_frame"], int)
    assert_steps_match(ep.steps, steps)
    assert ep.header == header.to_dict()
    assert (ep.header["asset"], ep.header["tracker"], ep.header["seed"]) == ("g1/wave_001", "pd_replay", 7)
    assert ep.summary == summary().to_dict()
    assert ep.summary["success"] is True
    assert ep.tf_messages == 120
    assert ep.joint_state_messages == 120
    assert ep.events == [e.to_dict() for e in EVENTS]


def test_foxglove_topics_schemas_and_messages(tmp_path, header):
    path = tmp_path / "run.mcap"
    steps = make_steps(40)
    write_episode(path, header, steps)

    with open(path, "rb") as f:
        reader = make_reader(f)
        s = reader.get_summary()
        assert s is not None
        channels = {c.topic: c for c in s.channels.values()}
        assert {t: (c.message_encoding, s.schemas[c.schema_id].name, s.schemas[c.schema_id].encoding)
                for t, c in channels.items()} == {
            STEP_TOPIC: ("json", "skillmotion.Step", "jsonschema"),
            TF_TOPIC: ("json", "foxglove.FrameTransforms", "jsonschema"),
            JOINT_STATES_TOPIC: ("json", "foxglove.JointStates", "jsonschema"),
            EVENTS_TOPIC: ("json", "skillmotion.Event", "jsonschema"),
        }
        counts = {channels[t].id: n for t, n in ((STEP_TOPIC, 40), (TF_TOPIC, 40), (JOINT_STATES_TOPIC, 40))}
        assert {k: s.statistics.channel_message_counts[k] for k in counts} == counts
        assert {m.name for m in reader.iter_metadata()} == {
            "skillmotion.episode_header", "skillmotion.episode_summary"
        }

        by_topic: dict[str, list] = {}
        validators: dict[int, jsonschema.Draft202012Validator] = {}
        for schema, channel, msg in reader.iter_messages():
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(orjson.loads(schema.data))
            data = orjson.loads(msg.data)
            validators[schema.id].validate(data)  # each message matches the schema its channel names
            by_topic.setdefault(channel.topic, []).append((msg.log_time, data))

    t37, tf = by_topic[TF_TOPIC][37]
    assert t37 == 740_000_000  # 37 * 0.02 s, not truncated to ...999
    frames = {t["child_frame_id"]: t for t in tf["transforms"]}
    assert [t["child_frame_id"] for t in tf["transforms"]] == list(BODIES)  # pelvis once
    assert {t["parent_frame_id"] for t in tf["transforms"]} == {"world"}
    w, x, y, z = steps[37].root_quat
    assert frames["pelvis"]["rotation"] == pytest.approx({"x": x, "y": y, "z": z, "w": w})
    w, x, y, z = steps[37].body_quat[2]
    assert frames["left_ankle_roll_link"]["rotation"] == pytest.approx({"x": x, "y": y, "z": z, "w": w})
    px, py, pz = steps[37].body_pos[1]
    assert frames["torso_link"]["translation"] == pytest.approx({"x": px, "y": py, "z": pz})
    assert frames["pelvis"]["timestamp"] == {"sec": 0, "nsec": 740_000_000}

    _, js = by_topic[JOINT_STATES_TOPIC][37]
    assert [j["name"] for j in js["joints"]] == list(header.joint_names)
    assert js["joints"][5]["position"] == pytest.approx(steps[37].q[5])
    assert js["joints"][5]["effort"] == pytest.approx(steps[37].torque[5])
    assert [d["kind"] for _, d in by_topic[EVENTS_TOPIC]] == ["segment_start", "seam"]


def test_killed_run_keeps_flushed_steps(tmp_path, header):
    path = tmp_path / "run.mcap"
    steps = make_steps(200)
    log = McapEpisodeLogger(path, flush_every=50, foxglove_every=1)
    log.open(header)
    log.event(EVENTS[0])
    for r in steps:
        log.step(r)
    killed = tmp_path / "killed.mcap"
    shutil.copyfile(path, killed)  # the bytes on disk now, as a SIGKILL would leave them
    log.close(summary())

    ep = read_episode_mcap(killed)
    assert ep.truncated
    assert ep.summary is None
    assert ep.header == header.to_dict()
    assert ep.events == [EVENTS[0].to_dict()]
    assert len(ep.steps) >= 150
    assert_steps_match(ep.steps, steps)
    # 200 is a multiple of flush_every, so the last flush put every message on disk; without it
    # the tail of step 199's messages would still sit in the file object's buffer.
    assert len(ep.steps) == ep.tf_messages == ep.joint_state_messages == 200

    # The finished file, cut at 60 %: a prefix of the steps, the header, no summary.
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    ep = read_episode_mcap(cut)
    assert ep.truncated
    assert ep.summary is None
    assert ep.header == header.to_dict()
    assert 100 <= len(ep.steps) < 200
    assert_steps_match(ep.steps, steps)
    assert ep.tf_messages in (len(ep.steps), len(ep.steps) - 1)  # the cut may fall inside one step


@pytest.mark.slow
def test_cut_at_any_byte_never_garbles(tmp_path, header):
    path = tmp_path / "run.mcap"
    steps = make_steps(3)
    write_episode(path, header, steps)
    data = path.read_bytes()
    full = read_episode_mcap(path)
    cut = tmp_path / "cut.mcap"
    previous = 0
    for n in range(0, len(data), 41):  # a prime stride lands inside every kind of record
        cut.write_bytes(data[:n])
        ep = read_episode_mcap(cut)
        assert ep.truncated
        assert ep.steps == full.steps[: len(ep.steps)]
        assert len(ep.steps) >= previous  # more bytes never recover fewer steps
        previous = len(ep.steps)
    assert previous == 3  # the sweep reached past the last step


def test_reader_rejects_a_file_that_is_not_mcap(tmp_path):
    path = tmp_path / "run.mcap"
    path.write_bytes(b'{"not": "mcap"}')
    with pytest.raises(ValueError, match="not an MCAP file"):
        read_episode_mcap(path)
    path.write_bytes(b"")  # killed before the first flush: an empty episode, not an error
    ep = read_episode_mcap(path)
    assert ep.truncated and ep.header is None and ep.steps == []


def test_close_after_failure_and_misuse(tmp_path, header):
    path = tmp_path / "run.mcap"
    steps = make_steps(5)
    log = McapEpisodeLogger(path, foxglove_every=1)
    log.close(summary())  # never opened: nothing to do, no file
    assert not path.exists()

    log = McapEpisodeLogger(path, foxglove_every=1)
    log.open(header)
    log.step(steps[0])
    bad = StepRecord(**{**steps[1].__dict__, "body_quat": np.zeros((3, 3))})  # unpacking 3 into w,x,y,z
    with pytest.raises(ValueError):
        log.step(bad)
    log.event(Event(time=0.02, kind="physics_failure", text="bad state"))
    log.close(summary(success=False))
    log.close(summary())  # second close is a no-op
    with pytest.raises(RuntimeError):
        log.step(steps[2])

    ep = read_episode_mcap(path)
    assert not ep.truncated
    assert ep.summary is not None and ep.summary["success"] is False
    assert [s["step"] for s in ep.steps] == [0]  # the bad record wrote nothing, not half a step
    assert ep.tf_messages == ep.joint_state_messages == 1
    assert ep.events[-1]["kind"] == "physics_failure"
