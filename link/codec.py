"""MAVLink 2 codec: our sequence numbers, robust decoding, counters. No I/O, no clock of its own.

``Codec.encode(msg)`` packs a message from our system/component with the next sequence number
(pymavlink only advances it inside ``send()``, which we never call). ``Codec.decode(data)`` accepts any
bytes — partial frames are kept until the rest arrives — and returns the good frames; bad CRCs,
garbage and unknown message ids are counted and dropped.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from link.dialect import MAVLinkMessage, mav

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Frame:
    """One decoded message and its header. ``raw`` is the frame's bytes as received."""

    msg: MAVLinkMessage
    src_system: int
    src_component: int
    seq: int
    msg_id: int
    raw: bytes

    @property
    def name(self) -> str:
        return str(self.msg.get_type())


@dataclass
class CodecStats:
    """Counters: frames decoded, frames dropped for a bad CRC or garbage, unknown message ids."""

    frames_in: int = 0
    frames_out: int = 0
    bad: int = 0
    unknown: int = 0
    bytes_in: int = 0
    dropped_by_id: dict[int, int] = field(default_factory=dict)


class Codec:
    """Encoder/decoder for one local MAVLink component.

    Args:
        sysid: our system id (1..255).
        compid: our component id (0..255).
    """

    def __init__(self, *, sysid: int, compid: int) -> None:
        if not (1 <= sysid <= 255 and 0 <= compid <= 255):
            raise ValueError(f"sysid must be 1..255 and compid 0..255, got {sysid}/{compid}")
        self.sysid = sysid
        self.compid = compid
        self._tx = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._rx = mav.MAVLink(None)
        self._rx.robust_parsing = True
        self._seq = 0
        self.stats = CodecStats()

    def encode(self, msg: MAVLinkMessage) -> bytes:
        """Pack ``msg`` as MAVLink 2 from (sysid, compid) with our next sequence number."""
        self._tx.seq = self._seq
        data = msg.pack(self._tx)
        self._seq = (self._seq + 1) % 256
        self.stats.frames_out += 1
        return data

    def decode(self, data: bytes) -> list[Frame]:
        """Feed received bytes; return the complete, valid frames they finish."""
        self.stats.bytes_in += len(data)
        out: list[Frame] = []
        try:
            msgs = self._rx.parse_buffer(data) or []
        except Exception as exc:  # pymavlink raises on some malformed headers even when robust
            log.debug("dropping undecodable bytes: %s", exc)
            self.stats.bad += 1
            self._reset_rx()
            return out
        for m in msgs:
            kind = m.get_type()
            if kind == "BAD_DATA":
                self.stats.bad += 1
                continue
            if kind.startswith("UNKNOWN") and int(m.get_msgId()) < 0:
                self.stats.bad += 1
                continue
            if kind.startswith("UNKNOWN"):
                self.stats.unknown += 1
                mid = int(m.get_msgId())
                self.stats.dropped_by_id[mid] = self.stats.dropped_by_id.get(mid, 0) + 1
                continue
            self.stats.frames_in += 1
            out.append(Frame(msg=m, src_system=int(m.get_srcSystem()), src_component=int(m.get_srcComponent()),
                             seq=int(m.get_seq()), msg_id=int(m.get_msgId()), raw=bytes(m.get_msgbuf())))
        return out

    def decode_datagram(self, data: bytes) -> list[Frame]:
        """Decode one UDP datagram. MAVLink frames never span datagrams, so bytes left over from the
        previous datagram (a truncated frame) are dropped and counted instead of swallowing this one."""
        if self.pending_bytes:
            self.stats.bad += 1
            self._reset_rx()
        frames = self.decode(data)
        if self.pending_bytes:
            self.stats.bad += 1
            self._reset_rx()
        return frames

    @property
    def pending_bytes(self) -> int:
        """Bytes held for an incomplete frame."""
        return len(self._rx.buf) - self._rx.buf_index

    def _reset_rx(self) -> None:
        self._rx = mav.MAVLink(None)
        self._rx.robust_parsing = True
