"""``FastWriter``: the ``mcap`` library's Writer with a faster ``add_message`` that writes the same bytes.

The recorder writes two or three MCAP messages per MAVLink frame (the decoded topic, ``/mavlink/raw``,
sometimes a Foxglove topic), thousands per second. mcap's ``Writer.add_message`` builds a ``Message``
dataclass and serialises it field by field through ``RecordBuilder`` (one ``struct.pack`` and one
``BytesIO.write`` per field, a seek back to patch the length): about 6 µs a message, the largest single cost
of recording. Here the same record is packed with one ``struct.pack`` of its fixed part, and the
statistics and message index are updated as the library does; chunking, compression, the summary and every
other record stay the library's. This leans on three private attributes of mcap's Writer and ChunkBuilder;
if a future mcap lacks them, the library's own ``add_message`` is used (slower, same file). A test writes
the same messages with both and compares the files byte for byte.

``hold``: while True, a chunk that is full is not closed until :meth:`release`, so that the two or three messages
of one MAVLink frame always land in the same chunk (a recorder killed between two chunks never keeps a frame's
decoded message without its raw bytes). The library's own ``add_message`` (the fallback) does not hold.
"""

from __future__ import annotations

import logging
import struct
from typing import Any

from mcap.records import MessageIndex
from mcap.writer import Writer

log = logging.getLogger(__name__)

_OPCODE_MESSAGE = 0x05
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel_id, sequence, log_time, publish_time
_MESSAGE_FIXED = 2 + 4 + 8 + 8


class FastWriter(Writer):
    """Same constructor and methods as ``mcap.writer.Writer``."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._stats = getattr(self, "_Writer__statistics", None)
        self._builder = getattr(self, "_Writer__chunk_builder", None)
        self._chunk_limit = getattr(self, "_Writer__chunk_size", None)
        self._fast = (self._stats is not None and self._builder is not None and self._chunk_limit is not None
                      and hasattr(self._builder, "record_writer") and hasattr(self._builder, "message_indices")
                      and hasattr(self, "_Writer__maybe_finalize_chunk"))
        if not self._fast:
            log.info("mcap internals differ from 1.x: recording with mcap's own add_message")
        self.hold = False

    def release(self) -> None:
        """End a hold: close the open chunk if it is full."""
        self.hold = False
        b = self._builder
        if self._fast and b is not None and b.record_writer._buffer.tell() > self._chunk_limit:
            self._Writer__maybe_finalize_chunk()  # type: ignore[attr-defined]

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        if not self._fast:
            super().add_message(channel_id=channel_id, log_time=log_time, data=data, publish_time=publish_time,
                                sequence=sequence)
            return
        st = self._stats
        if st.message_count == 0 or log_time < st.message_start_time:
            st.message_start_time = log_time
        if log_time > st.message_end_time:
            st.message_end_time = log_time
        st.channel_message_counts[channel_id] += 1
        st.message_count += 1

        b = self._builder
        if b.num_messages == 0 or log_time < b.message_start_time:
            b.message_start_time = log_time
        if log_time > b.message_end_time:
            b.message_end_time = log_time
        index = b.message_indices.get(channel_id)
        if index is None:
            index = b.message_indices[channel_id] = MessageIndex(channel_id=channel_id, records=[])
        buf = b.record_writer._buffer  # replaced at each chunk's end: read it every time
        index.records.append((log_time, buf.tell()))
        b.num_messages += 1
        buf.write(_MESSAGE_HEAD.pack(_OPCODE_MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence, log_time,
                                     publish_time))
        buf.write(data)
        if buf.tell() > self._chunk_limit and not self.hold:
            self._Writer__maybe_finalize_chunk()  # type: ignore[attr-defined]
