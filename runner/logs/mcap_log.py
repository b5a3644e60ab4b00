"""Stream one execution into an MCAP file that Foxglove opens and that survives a killed run.

Why the file looks the way it does:

* Unchunked, uncompressed (``use_chunking=False``): every message is a self-contained record
  written straight to the file, so a file cut at any byte still holds every complete message.
  A chunked file keeps up to a chunk in memory and loses it when the process dies. The cost is
  size (no compression) and no message index, which the episodes' lengths make irrelevant.
* The file is written in place, not under a temporary name, and the file object is flushed every
  ``flush_every`` steps (and after every event): a killed process leaves a readable file with
  all but at most the last ``flush_every`` steps, and the event that explains it. (Flush, not
  fsync: this guards against the process dying, not the machine.)
* Topics (all JSON messages with ``jsonschema`` schemas, so no code generation is needed):

  - ``/skillmotion/step`` (``skillmotion.Step``): the full per-step record minus body poses,
    the one message this project's tools read back (``read_episode_mcap``).
  - ``/tf`` (``foxglove.FrameTransforms``): world->pelvis from the root pose and world->body for
    every other body of ``EpisodeHeader.body_names``, so Foxglove's 3D panel draws the bodies'
    frames without a URDF.
  - ``/joint_states`` (``foxglove.JointStates``): Foxglove does define a joint-state schema
    (``foxglove.JointStates``, a timestamp and ``joints[]`` of name/position/velocity/effort, in
    foxglove-sdk's ``schemas/jsonschema``), so it is used instead of a ROS ``sensor_msgs/JointState``
    look-alike. Plot e.g. ``/joint_states.joints[:]{name=="left_knee_joint"}.position``. The
    schema is recent; a Foxglove too old to know it still plots the fields as plain JSON.
  - ``/skillmotion/events`` (``skillmotion.Event``): time, kind, text.

* Metadata: ``skillmotion.episode_header`` on open (``EpisodeHeader.to_dict``, strings as they are
  and everything else JSON-encoded, since MCAP metadata is str->str) and
  ``skillmotion.episode_summary`` on close (``EpisodeRecord.to_dict`` as one JSON string under
  ``"record"``). A file without the summary is a run that did not close.

NaN and infinities become JSON ``null`` (orjson's behaviour); a step after a physics failure
reads back with ``None`` entries rather than failing to serialise.

The writer, the schemas and the reader of the file are one module (over the project's 400 lines
on purpose): they define one format and change together.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, cast

import orjson
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC as MCAP_MAGIC
from mcap.writer import CompressionType, IndexType, Writer

from runner.records import EpisodeHeader, EpisodeRecord, Event, StepRecord
from skillmotion_io.codecs.mcap_asset import RUN_LOG_METADATA

STEP_TOPIC = "/skillmotion/step"
TF_TOPIC = "/tf"
JOINT_STATES_TOPIC = "/joint_states"
EVENTS_TOPIC = "/skillmotion/events"
HEADER_METADATA = RUN_LOG_METADATA  # how skillmotion_io tells a run log from an asset MCAP
SUMMARY_METADATA = "skillmotion.episode_summary"
WORLD_FRAME = "world"
ROOT_FRAME = "pelvis"  # the G1's floating base; its pose is StepRecord.root_pos / root_quat
PROFILE = ""  # no MCAP profile: JSON messages are not ROS messages
LIBRARY = "skillmotion-runner"

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}
_NUMBERS = {"type": "array", "items": {"type": ["number", "null"]}}


def _xyz(title: str, keys: str) -> dict[str, Any]:
    return {
        "title": title,
        "type": "object",
        "properties": {k: {"type": "number"} for k in keys},
        "required": list(keys),
    }


# foxglove-sdk schemas/jsonschema/FrameTransforms.json, structure and names as published
# (descriptions shortened). Foxglove recognises the message by the schema name; the text is for
# tools that validate.
FRAME_TRANSFORMS_SCHEMA: dict[str, Any] = {
    "title": "foxglove.FrameTransforms",
    "description": "An array of FrameTransform messages",
    "type": "object",
    "properties": {
        "transforms": {
            "type": "array",
            "items": {
                "title": "foxglove.FrameTransform",
                "description": "A transform between two reference frames in 3D space",
                "type": "object",
                "properties": {
                    "timestamp": {**_TIME, "description": "Timestamp of transform"},
                    "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
                    "child_frame_id": {"type": "string", "description": "Name of the child frame"},
                    "translation": _xyz("foxglove.Vector3", "xyz"),
                    "rotation": _xyz("foxglove.Quaternion", "xyzw"),
                },
                "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
            },
            "description": "Array of transforms",
        }
    },
    "required": ["transforms"],
}

# foxglove-sdk schemas/jsonschema/JointStates.json (descriptions shortened).
JOINT_STATES_SCHEMA: dict[str, Any] = {
    "title": "foxglove.JointStates",
    "description": "The state of a set of joints at a given time.",
    "type": "object",
    "properties": {
        "timestamp": {**_TIME, "description": "Timestamp of the joint states"},
        "joints": {
            "type": "array",
            "items": {
                "title": "foxglove.JointState",
                "description": "The state of a single joint (revolute or prismatic).",
                "type": "object",
                "properties": {
                    "name": {"type": "string", "description": "Joint name"},
                    "position": {"type": "number", "description": "rad or m"},
                    "velocity": {"type": "number", "description": "rad/s or m/s"},
                    "acceleration": {"type": "number", "description": "rad/s^2 or m/s^2"},
                    "effort": {"type": "number", "description": "Nm or N"},
                },
                "required": ["name"],
            },
            "description": "Joint states",
        },
    },
    "required": ["timestamp", "joints"],
}

STEP_SCHEMA: dict[str, Any] = {
    "title": "skillmotion.Step",
    "description": "The state after one control step (runner.records.StepRecord without body poses). "
    "Arrays in EpisodeHeader.joint_names order, quaternions w,x,y,z, world frame, null for NaN.",
    "type": "object",
    "properties": {
        "time": {"type": "number", "description": "s since the episode start"},
        "step": {"type": "integer"},
        "q": _NUMBERS,
        "qd": _NUMBERS,
        "target": {**_NUMBERS, "description": "PD position targets"},
        "action": {**_NUMBERS, "description": "raw policy output"},
        "torque": {**_NUMBERS, "description": "mean applied joint torque over the control step"},
        "root_pos": _NUMBERS,
        "root_quat": {**_NUMBERS, "description": "w,x,y,z"},
        "contacts": {**_NUMBERS, "description": "left, right foot on the floor (1) or not (0)"},
        "ref_frame": {"type": "integer"},
        "segment": {"type": "integer", "description": "index into EpisodeHeader.segments"},
        "ref_q": _NUMBERS,
        "ref_root_pos": _NUMBERS,
        "ref_root_quat": {**_NUMBERS, "description": "w,x,y,z"},
    },
}
STEP_SCHEMA["required"] = list(STEP_SCHEMA["properties"])

EVENT_SCHEMA: dict[str, Any] = {
    "title": "skillmotion.Event",
    "type": "object",
    "properties": {
        "time": {"type": "number", "description": "s since the episode start"},
        "kind": {"type": "string", "description": "fall, seam, segment_start, physics_failure, end ..."},
        "text": {"type": "string"},
    },
    "required": ["time", "kind", "text"],
}


def _ns(t: float) -> int:
    # round, not int(): 0.07 * 1e9 is 69999999.99999999, and truncating it shifts a step onto
    # the previous nanosecond, which makes equal control grids disagree.
    return max(0, round(float(t) * 1e9))


class McapEpisodeLogger:
    """An ``EpisodeLogger`` that streams one episode to an MCAP file at ``path``.

    Memory stays bounded: an unchunked writer keeps no messages, only per-channel counters.
    """

    def __init__(self, path: Path, flush_every: int = 50, foxglove_every: int = 2) -> None:
        if flush_every < 1:
            raise ValueError(f"flush_every must be >= 1, got {flush_every}")
        self.path = Path(path)
        self.flush_every = flush_every
        # /tf and /joint_states are for looking at in Foxglove: 25 Hz is plenty and halves the cost;
        # /skillmotion/step keeps every control step
        self.foxglove_every = max(int(foxglove_every), 1)
        self._file: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._closed = False
        self._unflushed = 0

    def open(self, header: EpisodeHeader) -> None:
        if self._writer is not None or self._closed:
            raise RuntimeError(f"{self.path}: a logger writes one episode; open() called again")
        # Everything constant per episode is fixed here so step() only converts arrays.
        self._joint_names = list(header.joint_names)
        self._body_idx = [i for i, n in enumerate(header.body_names) if n != ROOT_FRAME]
        self._body_frames = [header.body_names[i] for i in self._body_idx]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        file = open(self.path, "wb")  # lives until close()
        try:
            writer = Writer(
                file,
                use_chunking=False,
                compression=CompressionType.NONE,
                index_types=IndexType.METADATA,  # no chunks to index; metadata index lets readers seek
            )
            writer.start(profile=PROFILE, library=LIBRARY)
            self._step_ch = self._channel(writer, STEP_TOPIC, STEP_SCHEMA)
            self._tf_ch = self._channel(writer, TF_TOPIC, FRAME_TRANSFORMS_SCHEMA)
            self._js_ch = self._channel(writer, JOINT_STATES_TOPIC, JOINT_STATES_SCHEMA)
            self._event_ch = self._channel(writer, EVENTS_TOPIC, EVENT_SCHEMA)
            writer.add_metadata(HEADER_METADATA, _metadata_values(header.to_dict()))
            file.flush()
        except BaseException:
            file.close()
            raise
        self._file, self._writer = file, writer

    @staticmethod
    def _channel(writer: Writer, topic: str, schema: dict[str, Any]) -> int:
        schema_id = writer.register_schema(schema["title"], "jsonschema", orjson.dumps(schema))
        return writer.register_channel(topic, "json", schema_id)

    def step(self, record: StepRecord) -> None:
        writer, file = self._require_open()
        t = float(record.time)
        ns = _ns(t)
        seq = int(record.step)
        stamp = {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
        step = {
            "time": t,
            "step": seq,
            "q": record.q,
            "qd": record.qd,
            "target": record.target,
            "action": record.action,
            "torque": record.torque,
            "root_pos": record.root_pos,
            "root_quat": record.root_quat,
            "contacts": record.contacts,
            "ref_frame": int(record.ref_frame),
            "segment": int(record.segment),
            "ref_q": record.ref_q,
            "ref_root_pos": record.ref_root_pos,
            "ref_root_quat": record.ref_root_quat,
        }
        # Serialise everything before writing any, so a bad record logs nothing rather than half a step.
        # NumPy arrays go to orjson directly (NaN becomes null, as for floats).
        payloads = [(self._step_ch, orjson.dumps(step, option=orjson.OPT_SERIALIZE_NUMPY))]
        if seq % self.foxglove_every == 0:
            root_pos, root_quat = record.root_pos.tolist(), record.root_quat.tolist()
            transforms = [_transform(stamp, ROOT_FRAME, root_pos, root_quat)]
            if self._body_idx:
                body_pos = record.body_pos[self._body_idx].tolist()
                body_quat = record.body_quat[self._body_idx].tolist()
                transforms += [_transform(stamp, *b) for b in zip(self._body_frames, body_pos, body_quat)]
            joints = [
                {"name": n, "position": p, "velocity": v, "effort": e}
                for n, p, v, e in zip(self._joint_names, record.q.tolist(), record.qd.tolist(), record.torque.tolist())
            ]
            payloads.append((self._tf_ch, orjson.dumps({"transforms": transforms})))
            payloads.append((self._js_ch, orjson.dumps({"timestamp": stamp, "joints": joints})))
        for channel, data in payloads:
            writer.add_message(channel, ns, data, ns, seq)

        self._unflushed += 1
        if self._unflushed >= self.flush_every:
            file.flush()
            self._unflushed = 0

    def event(self, event: Event) -> None:
        writer, file = self._require_open()
        ns = _ns(event.time)
        data = orjson.dumps({"time": float(event.time), "kind": event.kind, "text": event.text})
        writer.add_message(self._event_ch, ns, data, ns)
        # Events are rare and often the last thing before a crash (fall, physics failure).
        file.flush()

    def close(self, record: EpisodeRecord) -> None:
        """Write the summary and the MCAP footer; a no-op when not open or already closed.

        The file is closed even if the summary or the footer cannot be written, so a runner that
        calls ``close`` from its failure path never leaks the handle.
        """
        writer, file = self._writer, self._file
        self._writer, self._file, self._closed = None, None, True
        if writer is None or file is None:
            return
        try:
            try:
                summary = orjson.dumps(record.to_dict()).decode()
                writer.add_metadata(SUMMARY_METADATA, {"record": summary})
            finally:
                writer.finish()
        finally:
            file.close()

    def _require_open(self) -> tuple[Writer, IO[bytes]]:
        if self._writer is None or self._file is None:
            state = "closed" if self._closed else "not opened"
            raise RuntimeError(f"{self.path}: logger is {state}")
        return self._writer, self._file


def _transform(stamp: dict[str, int], child: str, pos: list[float], quat_wxyz: list[float]) -> dict[str, Any]:
    w, x, y, z = quat_wxyz
    return {
        "timestamp": stamp,
        "parent_frame_id": WORLD_FRAME,
        "child_frame_id": child,
        "translation": {"x": pos[0], "y": pos[1], "z": pos[2]},
        "rotation": {"x": x, "y": y, "z": z, "w": w},
    }


def _metadata_values(d: dict[str, Any]) -> dict[str, str]:
    return {k: v if isinstance(v, str) else orjson.dumps(v).decode() for k, v in d.items()}


# EpisodeHeader fields stored verbatim; every other value was JSON-encoded. Knowing which is which
# keeps e.g. an asset named "123" a string on the way back.
_HEADER_STR_FIELDS = frozenset(f.name for f in dataclasses.fields(EpisodeHeader) if f.type in ("str", str))


def _header_from_metadata(values: dict[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in values.items():
        if k in _HEADER_STR_FIELDS:
            out[k] = v
            continue
        try:
            out[k] = orjson.loads(v)
        except orjson.JSONDecodeError:
            out[k] = v  # a field added later as a plain string
    return out


@dataclass(frozen=True)
class McapEpisode:
    """What ``read_episode_mcap`` recovered from one file."""

    header: dict[str, Any] | None  # EpisodeHeader.to_dict(), None if the file ends before it
    steps: list[dict[str, Any]]  # /skillmotion/step messages in file order
    events: list[dict[str, Any]]  # {"time", "kind", "text"}
    summary: dict[str, Any] | None  # EpisodeRecord.to_dict(), None for a run that never closed
    truncated: bool  # the file ends before the MCAP footer (killed run, cut copy)
    tf_messages: int
    joint_state_messages: int


class _Truncated(McapError):
    pass


class _StrictReader:
    """A file wrapper that raises on a short read.

    mcap's StreamReader reads a message's payload with one ``read(n)`` and keeps whatever comes
    back, so a file cut inside a message yields that message with a shortened payload. Refusing
    short reads turns the cut into an error at the record it falls in, and drops that record.
    """

    def __init__(self, f: IO[bytes]) -> None:
        self._f = f

    def read(self, n: int = -1) -> bytes:
        data = self._f.read(n)
        if data and n >= 0 and len(data) < n:
            raise _Truncated
        return data  # b"" at a record boundary: StreamReader raises EndOfFile itself


def read_episode_mcap(path: Path | str) -> McapEpisode:
    """Read a file written by ``McapEpisodeLogger``, complete or cut anywhere.

    Records are read sequentially (no summary section needed); reading stops at the first
    incomplete record and everything before it is returned with ``truncated=True``. Raises
    ``ValueError`` for a file that does not start like an MCAP file, which no cut produces.
    """
    header: dict[str, Any] | None = None
    summary: dict[str, Any] | None = None
    steps: list[dict[str, Any]] = []
    events: list[dict[str, Any]] = []
    tf = js = 0
    topics: dict[int, str] = {}
    truncated = True
    with open(path, "rb") as f:
        if not MCAP_MAGIC.startswith(f.read(len(MCAP_MAGIC))):  # a prefix is a file cut in the magic
            raise ValueError(f"{path}: not an MCAP file")
        f.seek(0)
        try:
            for rec in StreamReader(cast(IO[bytes], _StrictReader(f))).records:  # reads like a file
                if isinstance(rec, Message):
                    topic = topics.get(rec.channel_id)
                    if topic == STEP_TOPIC:
                        steps.append(orjson.loads(rec.data))
                    elif topic == TF_TOPIC:
                        tf += 1
                    elif topic == JOINT_STATES_TOPIC:
                        js += 1
                    elif topic == EVENTS_TOPIC:
                        events.append(orjson.loads(rec.data))
                elif isinstance(rec, Channel):
                    topics[rec.id] = rec.topic
                elif isinstance(rec, Metadata):
                    if rec.name == HEADER_METADATA:
                        header = _header_from_metadata(rec.metadata)
                    elif rec.name == SUMMARY_METADATA:
                        summary = orjson.loads(rec.metadata["record"])
            truncated = False  # the records iterator ends only after the footer and the closing magic
        except McapError:  # EndOfFile, _Truncated, or a bad length or magic where the file was cut
            pass
    return McapEpisode(
        header=header,
        steps=steps,
        events=events,
        summary=summary,
        truncated=truncated,
        tf_messages=tf,
        joint_state_messages=js,
    )
