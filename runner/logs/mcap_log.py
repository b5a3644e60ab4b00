"""Stream one execution into an MCAP file that Foxglove opens and that survives a killed run.

Why the file looks the way it does:

* Unchunked, uncompressed (the layout of ``mcap``'s ``Writer`` with ``use_chunking=False``):
  every message is a self-contained record in the file, so a file cut at any byte still holds
  every complete message. A chunked file keeps up to a chunk in memory and loses it when the
  process dies. The cost is size (no compression) and no message index, which the episodes'
  lengths make irrelevant.
* Steps are held and encoded ``flush_every`` at a time (and before every event), each batch's
  records packed and written in one write followed by a flush (``skillmotion_runner.logs.mcap_stream``);
  ``step`` itself only checks and keeps the record. Encoding a batch at once, away from the
  physics and policy between steps, cost about half what encoding each step as it came did in
  the runner's loop (measured on the TWIST2 walk). The file is written in place, not under a
  temporary name: a killed process leaves a readable file with all but at most the last
  ``flush_every`` steps, and the event that explains it. (Flush, not fsync: this guards against
  the process dying, not the machine.)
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

The writer, the project's schemas and the reader of the file are one module: they define one
format and change together. Foxglove's schemas and payloads are ``skillmotion_runner.logs.mcap_foxglove``'s,
the record-level writing ``skillmotion_runner.logs.mcap_stream``'s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, cast

import numpy as np
import orjson
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC as MCAP_MAGIC

from skillmotion_io.codecs.mcap_asset import RUN_LOG_METADATA
from skillmotion_runner.logs.mcap_foxglove import (
    FRAME_TRANSFORMS_SCHEMA,
    JOINT_STATES_SCHEMA,
    FoxgloveMessages,
)
from skillmotion_runner.logs.mcap_stream import McapStream
from skillmotion_runner.records import EpisodeHeader, EpisodeRecord, Event, StepRecord

STEP_TOPIC = "/skillmotion/step"
TF_TOPIC = "/tf"
JOINT_STATES_TOPIC = "/joint_states"
EVENTS_TOPIC = "/skillmotion/events"
HEADER_METADATA = RUN_LOG_METADATA  # how skillmotion_io tells a run log from an asset MCAP
SUMMARY_METADATA = "skillmotion.episode_summary"
ROOT_FRAME = "pelvis"  # the G1's floating base; its pose is StepRecord.root_pos / root_quat
PROFILE = ""  # no MCAP profile: JSON messages are not ROS messages
LIBRARY = "skillmotion-runner"

_NUMBERS = {"type": "array", "items": {"type": ["number", "null"]}}


STEP_SCHEMA: dict[str, Any] = {
    "title": "skillmotion.Step",
    "description": "The state after one control step (skillmotion_runner.records.StepRecord without body poses). "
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


_ARRAYS = ("q", "qd", "target", "action", "torque", "root_pos", "root_quat", "contacts", "ref_q", "ref_root_pos",
           "ref_root_quat")  # the step message's arrays, in its key order
_FIXED_SHAPES = {"root_pos": (3,), "root_quat": (4,), "ref_root_pos": (3,), "ref_root_quat": (4,)}


class McapEpisodeLogger:
    """An ``EpisodeLogger`` that streams one episode to an MCAP file at ``path``.

    Steps are held for ``flush_every`` steps (or until an event or ``close``) and then encoded
    and written together (``skillmotion_runner.logs.mcap_stream``). Memory stays bounded by that batch. A
    record is checked when it arrives, so a bad one raises from ``step`` and logs nothing.
    Records are kept by reference until written: their arrays must not change afterwards
    (``StepRecord`` is a snapshot; the runner's are fresh arrays every step).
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
        self._stream: McapStream | None = None
        self._closed = False
        self._batch: list[StepRecord] = []
        self._signature: tuple[Any, ...] | None = None  # shapes and dtypes of the batch's arrays

    def open(self, header: EpisodeHeader) -> None:
        if self._stream is not None or self._closed:
            raise RuntimeError(f"{self.path}: a logger writes one episode; open() called again")
        # Everything constant per episode is fixed here so a batch only converts arrays.
        self._joint_names = list(header.joint_names)
        self._body_idx = np.array([i for i, n in enumerate(header.body_names) if n != ROOT_FRAME], dtype=np.int64)
        self._foxglove = FoxgloveMessages([ROOT_FRAME] + [header.body_names[i] for i in self._body_idx],
                                           self._joint_names)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        file = open(self.path, "wb")  # lives until close()
        try:
            stream = McapStream(file, profile=PROFILE, library=LIBRARY)
            self._step_ch = self._channel(stream, STEP_TOPIC, STEP_SCHEMA)
            self._tf_ch = self._channel(stream, TF_TOPIC, FRAME_TRANSFORMS_SCHEMA)
            self._js_ch = self._channel(stream, JOINT_STATES_TOPIC, JOINT_STATES_SCHEMA)
            self._event_ch = self._channel(stream, EVENTS_TOPIC, EVENT_SCHEMA)
            stream.metadata(HEADER_METADATA, _metadata_values(header.to_dict()))
            file.flush()
        except BaseException:
            file.close()
            raise
        self._file, self._stream = file, stream

    @staticmethod
    def _channel(stream: McapStream, topic: str, schema: dict[str, Any]) -> int:
        schema_id = stream.schema(schema["title"], "jsonschema", orjson.dumps(schema))
        return stream.channel(topic, "json", schema_id)

    def step(self, record: StepRecord) -> None:
        self._require_open()
        arrays = [getattr(record, k) for k in _ARRAYS]
        arrays += (record.body_pos, record.body_quat)
        signature = (*(getattr(a, "shape", None) for a in arrays), *(getattr(a, "dtype", None) for a in arrays))
        if signature != self._signature:
            self._write_batch()  # a batch is stacked: it holds records of one signature
            self._check(record)
            self._signature = signature
        self._batch.append(record)
        if len(self._batch) >= self.flush_every:
            self._write_batch()

    def event(self, event: Event) -> None:
        stream, file = self._require_open()
        self._write_batch()  # the steps before the event come before it in the file
        ns = _ns(event.time)
        data = orjson.dumps({"time": float(event.time), "kind": event.kind, "text": event.text})
        stream.messages([(self._event_ch, ns, 0, data)])
        # Events are rare and often the last thing before a crash (fall, physics failure).
        file.flush()

    def close(self, record: EpisodeRecord) -> None:
        """Write the held steps, the summary and the MCAP footer; a no-op when not open or already closed.

        The file is closed even if the steps, the summary or the footer cannot be written, so a
        runner that calls ``close`` from its failure path never leaks the handle.
        """
        stream, file = self._stream, self._file
        if stream is None or file is None:
            self._closed = True
            return
        try:
            try:
                try:
                    self._write_batch()
                finally:
                    self._stream, self._file, self._closed = None, None, True
                    self._batch = []
                summary = orjson.dumps(record.to_dict()).decode()
                stream.metadata(SUMMARY_METADATA, {"record": summary})
            finally:
                stream.finish()
        finally:
            file.close()

    @property
    def buffered_steps(self) -> int:
        """Steps received but not yet written: fewer than ``flush_every`` between calls."""
        return len(self._batch)

    def _require_open(self) -> tuple[McapStream, IO[bytes]]:
        if self._stream is None or self._file is None:
            state = "closed" if self._closed else "not opened"
            raise RuntimeError(f"{self.path}: logger is {state}")
        return self._stream, self._file

    def _check(self, record: StepRecord) -> None:
        """Raise ``ValueError`` naming the field if ``record`` cannot be encoded; write nothing."""
        where = f"{self.path}: step record {getattr(record, 'step', '?')}"
        for k in (*_ARRAYS, "body_pos", "body_quat"):
            a = getattr(record, k)
            if not isinstance(a, np.ndarray) or a.dtype.kind not in "biuf":
                raise ValueError(f"{where}: {k} must be a numeric NumPy array, got {type(a).__name__}"
                                 f"{'' if not isinstance(a, np.ndarray) else ' of ' + str(a.dtype)}")
            want = _FIXED_SHAPES.get(k)
            if (want is not None and a.shape != want) or (want is None and k in _ARRAYS and a.ndim != 1):
                raise ValueError(f"{where}: {k} has shape {a.shape}, expected {want or '(n,)'}")
        need = int(self._body_idx.max()) + 1 if len(self._body_idx) else 0
        for k, width in (("body_pos", 3), ("body_quat", 4)):
            a = getattr(record, k)
            if a.ndim != 2 or a.shape[1] != width or a.shape[0] < need:
                raise ValueError(f"{where}: {k} has shape {a.shape}, expected ({need} or more, {width}): "
                                 "a row per EpisodeHeader.body_names")
        self._encode([record])  # anything orjson refuses raises here, before the record is kept

    def _write_batch(self) -> None:
        records, self._batch = self._batch, []
        if not records:
            return
        stream, file = self._require_open()
        stream.messages(self._encode(records))
        file.flush()

    def _encode(self, records: list[StepRecord]) -> list[tuple[int, int, int, bytes]]:
        """The messages of ``records`` as (channel, log time, sequence, data), in file order: per step
        its ``/skillmotion/step`` message, then its ``/tf`` and ``/joint_states`` when it has them
        (so a file cut anywhere holds whole steps, as the unbatched writer's did)."""
        every = self.foxglove_every
        fox = [r for r in records if int(r.step) % every == 0]
        if fox:  # the Foxglove topics' numbers for the whole batch, as Python floats
            pos = np.concatenate([np.stack([r.root_pos for r in fox])[:, None],
                                  np.stack([r.body_pos for r in fox])[:, self._body_idx]], axis=1).tolist()
            quat = np.concatenate([np.stack([r.root_quat for r in fox])[:, None],
                                   np.stack([r.body_quat for r in fox])[:, self._body_idx]], axis=1).tolist()
            q, qd, torque = (np.stack([getattr(r, k) for r in fox]).tolist() for k in ("q", "qd", "torque"))
        out, j, numpy = [], 0, orjson.OPT_SERIALIZE_NUMPY
        for r in records:
            t = float(r.time)
            ns, seq = _ns(t), int(r.step)
            # NumPy arrays go to orjson directly (NaN becomes null, as for floats)
            out.append((self._step_ch, ns, seq, orjson.dumps({
                "time": t, "step": seq, "q": r.q, "qd": r.qd, "target": r.target, "action": r.action,
                "torque": r.torque, "root_pos": r.root_pos, "root_quat": r.root_quat, "contacts": r.contacts,
                "ref_frame": int(r.ref_frame), "segment": int(r.segment), "ref_q": r.ref_q,
                "ref_root_pos": r.ref_root_pos, "ref_root_quat": r.ref_root_quat}, option=numpy)))
            if seq % every == 0:
                out.append((self._tf_ch, ns, seq, self._foxglove.tf(ns, pos[j], quat[j])))
                out.append((self._js_ch, ns, seq, self._foxglove.joint_states(ns, q[j], qd[j], torque[j])))
                j += 1
        return out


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
