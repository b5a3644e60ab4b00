"""The low-level half of the MCAP run log: JSON messages from templates, records written in bulk.

Why this exists instead of ``mcap.writer.Writer.add_message`` and one ``orjson.dumps`` of a dict
per message: at 50 Hz with three messages a step, building the dicts (a frame transform or a
joint state is a small dict of dicts) and the writer's per-message record building were the run
log's whole cost, a few tens of microseconds a step. Here a message kind is a **template**: the
fixed bytes of its JSON text (keys, names, separators) around numeric **slots**. The numbers of a
batch of steps are formatted by one ``orjson.dumps`` of a NumPy array per field and split into
tokens, and a message is its template's pieces joined around its tokens. The records around the
messages (header, schemas, channels, metadata, the summary section and footer) are the ``mcap``
package's own record types, so the layout is the package's unchunked one.

The text is what ``orjson.dumps`` of the equivalent dict gives (the templates are cut out of
such a dump), except that a number is formatted as NumPy's value by orjson: NaN and infinities
are ``null`` either way; only the exponent of a huge number is spelled differently (``1e22``,
not ``1e+22``), which reads back as the same value.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable, Sequence
from typing import IO, Any

import numpy as np
import orjson
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

SLOT = "\ue000"  # a private-use character: marks a numeric slot in a template's sample object
STAMP = "\ue001"  # marks where a message's timestamp object goes (the same in every place of a message)
_SLOT_JSON = orjson.dumps(SLOT)
_STAMP_JSON = orjson.dumps(STAMP)
_NUMPY = orjson.OPT_SERIALIZE_NUMPY
_MESSAGE_HEADER = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log time, publish time
_MESSAGE_FIXED = 2 + 4 + 8 + 8  # the message record's fields before its data


class JsonTemplate:
    """A JSON message's fixed text around ``slots`` numeric slots, cut from a sample object.

    In the sample, a scalar slot is the string ``SLOT`` and an array slot the list ``[SLOT]``; a
    scalar's token is one number and an array's the numbers between its brackets. The string
    ``STAMP`` stands for a ``{"sec", "nsec"}`` timestamp, filled in per message by ``render``.
    """

    def __init__(self, sample: Any) -> None:
        text = orjson.dumps(sample)
        pieces = text.split(_SLOT_JSON)
        if SLOT.encode() in b"".join(pieces):
            raise ValueError("a template's fixed text may not contain the slot marker")
        self.slots = len(pieces) - 1
        self.stamped = _STAMP_JSON in text
        self._parts: list[bytes] = [b""] * (2 * self.slots + 1)
        self._parts[0::2] = pieces

    def render(self, rows: Iterable[Sequence[bytes]], stamps_ns: Sequence[int] | None = None) -> list[bytes]:
        """One message per row of tokens (``slots`` each); ``stamps_ns`` the timestamps if ``STAMP`` is used."""
        parts, out = self._parts, []
        for row in rows:
            parts[1::2] = row  # raises if the row has the wrong number of tokens
            out.append(b"".join(parts))
        if self.stamped:
            if stamps_ns is None or len(stamps_ns) != len(out):
                raise ValueError("a stamped template needs one timestamp per message")
            out = [m.replace(_STAMP_JSON, b'{"sec":%d,"nsec":%d}' % divmod(ns, 1_000_000_000))
                   for m, ns in zip(out, stamps_ns)]
        return out

    def render_flat(self, tokens: list[bytes], stamps_ns: Sequence[int] | None = None) -> list[bytes]:
        """``render`` of a flat token list, ``slots`` tokens a message."""
        s = self.slots
        if s == 0:
            return self.render([[]] * len(stamps_ns or ()), stamps_ns)
        return self.render((tokens[i:i + s] for i in range(0, len(tokens), s)), stamps_ns)


def scalar_tokens(values: np.ndarray) -> list[bytes]:
    """Each number of a non-empty 1-D array as JSON (NaN and infinities ``null``)."""
    return orjson.dumps(np.ascontiguousarray(values), option=_NUMPY)[1:-1].split(b",")


def row_tokens(rows: np.ndarray) -> list[bytes]:
    """Each row of a non-empty 2-D array as the JSON between its brackets (``b""`` for no columns)."""
    return orjson.dumps(np.ascontiguousarray(rows), option=_NUMPY)[2:-2].split(b"],[")


class McapStream:
    """An unchunked, uncompressed MCAP file written record by record to ``file``, messages in bulk.

    The layout is ``mcap.writer.Writer``'s with ``use_chunking=False`` and a metadata index: data
    records as they come, then the summary (schemas, channels, statistics, metadata index and the
    summary offsets) and the footer, so the ``mcap`` readers and Foxglove read it as theirs.
    Nothing is buffered here: every call writes its records to ``file`` at once.
    """

    def __init__(self, file: IO[bytes], *, profile: str, library: str) -> None:
        self._file = file
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._metadata_index: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self._messages = 0
        self._start_time = self._end_time = 0
        file.write(MCAP0_MAGIC)
        self._write(Header(profile=profile, library=library))

    def _write(self, record: Any) -> int:
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        self._file.write(data)
        return len(data)

    def schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._write(schema)
        return schema.id

    def channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata={})
        self._channels.append(channel)
        self._write(channel)
        return channel.id

    def metadata(self, name: str, values: dict[str, str]) -> None:
        offset = self._file.tell()
        length = self._write(Metadata(name=name, metadata=values))
        self._metadata_index.append(MetadataIndex(offset=offset, length=length, name=name))

    def messages(self, messages: Sequence[tuple[int, int, int, bytes]]) -> None:
        """Message records ``(channel, log time = publish time, sequence, data)``, in order, in one write."""
        if not messages:
            return
        pack, parts, counts = _MESSAGE_HEADER.pack, [], self._counts
        for channel, t, seq, data in messages:
            parts.append(pack(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel, seq, t, t))
            parts.append(data)
            counts[channel] = counts.get(channel, 0) + 1
        self._file.write(b"".join(parts))
        times = [m[1] for m in messages]
        lo, hi = min(times), max(times)
        self._start_time = lo if self._messages == 0 else min(lo, self._start_time)
        self._end_time = max(hi, self._end_time)
        self._messages += len(messages)

    def finish(self) -> None:
        """The data end, the summary section, the footer and the closing magic (``file`` stays open)."""
        self._write(DataEnd(data_section_crc=0))
        summary_start = self._file.tell()
        builder = RecordBuilder()
        offsets = []
        stats = Statistics(message_count=self._messages, schema_count=len(self._schemas),
                           channel_count=len(self._channels), attachment_count=0,
                           metadata_count=len(self._metadata_index), chunk_count=0,
                           message_start_time=self._start_time, message_end_time=self._end_time,
                           channel_message_counts=dict(self._counts))
        groups = ((Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels), (Opcode.STATISTICS, [stats]),
                  (Opcode.METADATA_INDEX, self._metadata_index))
        for opcode, records in groups:
            start = builder.count
            for record in records:
                record.write(builder)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=builder.count - start))
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start),
                         zlib.crc32(summary))
        self._file.write(summary)
        self._write(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                           summary_crc=crc))
        self._file.write(MCAP0_MAGIC)
