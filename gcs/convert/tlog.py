"""tlog files (MAVProxy, QGroundControl, Mission Planner): records of an 8-byte big-endian timestamp (Unix
µs) followed by one MAVLink frame (v1 ``0xFE`` or v2 ``0xFD``; a signed v2 frame carries 13 more bytes).

Reading (:func:`iter_tlog`) validates each frame with the project's dialect (``link.dialect``): magic,
length, MAVLink 2 incompat flags, CRC with the message's CRC-extra; the timestamp must fit MCAP's uint64
once in ns. A frame whose message id the dialect does not know cannot have its CRC checked; it is kept
(raw only, ``msg`` None) when the record after it starts where it should (a magic byte 8 bytes on) or the
file ends there. Bytes that are no valid record (garbage, a damaged or partial tail) are skipped and
counted; reading resynchronises on the next record whose frame has a good CRC and is followed by another
good record, a partial record or the end of the file (so a chance CRC match inside garbage is not taken
for a frame). No I/O here: the caller passes the file's bytes.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Iterator
from dataclasses import dataclass

from link.dialect import MAVLinkMessage, mav

TIMESTAMP_LEN = 8
MAGIC_V1, MAGIC_V2 = 0xFE, 0xFD
SIGNATURE_LEN = 13
_HEADER_V1, _HEADER_V2 = 6, 10
_MIN_FRAME = _HEADER_V1 + 2
_MAGIC_RE = re.compile(b"[\xfd\xfe]")
_TS = struct.Struct(">Q")
#: Largest timestamp whose log time (× 1000, ns) fits MCAP's uint64; a record beyond it is damaged.
MAX_TIME_US = (2**64 - 1) // 1000


@dataclass(frozen=True)
class TlogRecord:
    """One tlog record.

    Attributes:
        time_us: the record's timestamp, Unix epoch µs (as the logger wrote it).
        raw: the frame's bytes exactly as logged (signature included).
        msg: the decoded message, or None for a message id the dialect does not know (raw only).
    """

    time_us: int
    raw: bytes
    msg: MAVLinkMessage | None


@dataclass
class TlogStats:
    """What :func:`iter_tlog` read: counts of frames and bytes, and where bytes were skipped."""

    bytes_total: int = 0
    frames: int = 0
    unknown_frames: int = 0
    bytes_skipped: int = 0
    skipped_runs: int = 0
    first_skip_offset: int | None = None

    def skip(self, start: int, end: int) -> None:
        """Count bytes [start, end) of the file as skipped."""
        if end <= start:
            return
        self.bytes_skipped += end - start
        self.skipped_runs += 1
        if self.first_skip_offset is None:
            self.first_skip_offset = start


def frame_length(data: bytes, pos: int) -> int | None:
    """Length in bytes of the frame whose magic byte is at ``data[pos]``, from its header.

    Returns None if ``data[pos]`` is no magic byte, the header is cut off, or the MAVLink 2 incompat flags
    have a bit other than SIGNED.
    """
    n = len(data)
    if pos + 3 > n:
        return None
    magic, payload_len, flags = data[pos], data[pos + 1], data[pos + 2]
    if magic == MAGIC_V2:
        if flags & ~0x01:
            return None
        return _HEADER_V2 + payload_len + 2 + (SIGNATURE_LEN if flags & 0x01 else 0)
    if magic == MAGIC_V1:
        return _HEADER_V1 + payload_len + 2
    return None


class _Scanner:
    """Classifies the record starting at a byte offset of one tlog's bytes."""

    OK, UNKNOWN, PARTIAL, BAD = range(4)

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.n = len(data)
        self._mav = mav.MAVLink(None)

    def classify(self, pos: int) -> tuple[int, TlogRecord | None, int]:
        """(kind, record, end offset) of the record at ``pos``; PARTIAL means it runs past the end."""
        data, n = self.data, self.n
        if n - pos < TIMESTAMP_LEN + _MIN_FRAME:
            return self.PARTIAL, None, n
        start = pos + TIMESTAMP_LEN
        length = frame_length(data, start)
        if length is None:
            return self.BAD, None, pos
        end = start + length
        if end > n:
            return self.PARTIAL, None, n
        raw = data[start:end]
        try:
            msg = self._mav.decode(bytearray(raw))
        except Exception:  # noqa: BLE001 - pymavlink raises MAVError, struct.error, ... for bad frames
            return self.BAD, None, pos
        time_us = _TS.unpack_from(data, pos)[0]
        if time_us > MAX_TIME_US:
            return self.BAD, None, pos
        if msg.get_type().startswith("UNKNOWN"):
            return self.UNKNOWN, TlogRecord(time_us, raw, None), end
        return self.OK, TlogRecord(time_us, raw, msg), end

    def followed_well(self, end: int) -> bool:
        """Whether a record may start at ``end``: the end of the file, or a magic byte 8 bytes on."""
        return end == self.n or (end + TIMESTAMP_LEN < self.n and self.data[end + TIMESTAMP_LEN] in
                                 (MAGIC_V1, MAGIC_V2))

    def resync(self, start: int) -> int:
        """Offset of the first good, confirmed record at or after ``start`` (the file's length if none)."""
        for m in _MAGIC_RE.finditer(self.data, start + TIMESTAMP_LEN):
            pos = m.start() - TIMESTAMP_LEN
            kind, _rec, end = self.classify(pos)
            if kind != self.OK:
                continue
            if end == self.n or self.classify(end)[0] in (self.OK, self.PARTIAL):
                return pos
        return self.n


def iter_tlog(data: bytes, stats: TlogStats | None = None) -> Iterator[TlogRecord]:
    """The records of a tlog's bytes, in file order, skipping (and counting in ``stats``) bad bytes."""
    st = TlogStats() if stats is None else stats
    st.bytes_total = len(data)
    sc = _Scanner(data)
    pos = 0
    while pos < sc.n:
        kind, rec, end = sc.classify(pos)
        if kind == sc.UNKNOWN and not sc.followed_well(end):
            kind = sc.BAD
        if kind in (sc.OK, sc.UNKNOWN) and rec is not None:
            st.frames += 1
            st.unknown_frames += kind == sc.UNKNOWN
            yield rec
            pos = end
            continue
        nxt = sc.n if kind == sc.PARTIAL else sc.resync(pos + 1)
        st.skip(pos, nxt)
        pos = nxt


def tlog_record(time_us: int, raw: bytes) -> bytes:
    """One tlog record: the 8-byte big-endian ``time_us`` (Unix µs) followed by the frame bytes."""
    return _TS.pack(time_us) + raw
