"""A minimal unchunked MCAP writer: the run log's records, its messages written in bulk.

Why this exists instead of ``mcap.writer.Writer.add_message``: the run log writes two to three
messages a control step, and the package's writer builds each record through a chain of Python
calls (a ``Message`` object, a ``RecordBuilder``, a write per record). Here a batch of messages
is packed with one precompiled ``struct`` per record header and written with one ``write``. The
records around the messages (header, schemas, channels, metadata, the summary section and the
footer) are the ``mcap`` package's own record types, laid out as its ``Writer`` lays out an
unchunked file with a metadata index, so its readers and Foxglove read the file as theirs (the
run log's files are byte-identical to the ``Writer``'s).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from typing import IO, Any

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

_MESSAGE_HEADER = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log time, publish time
_MESSAGE_FIXED = 2 + 4 + 8 + 8  # the message record's fields before its data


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
