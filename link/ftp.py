"""A minimal MAVFTP responder: refuse every request at once, so clients fall back quickly.

MAVProxy first tries to fetch ``@PARAM/param.pck`` over FILE_TRANSFER_PROTOCOL and, if the vehicle stays
silent, retries for about 11 s before it sends PARAM_REQUEST_LIST (docs/clients.md §3F). We answer
OpenFileRO with NAK FileNotFound, TerminateSession and ResetSessions with ACK, and anything else with
NAK UnknownCommand. No file system, no sessions, no timers, no events.

FILE_TRANSFER_PROTOCOL.payload (251 bytes), little-endian::

    0 seq uint16 | 2 session uint8 | 3 opcode uint8 | 4 size uint8 | 5 req_opcode uint8
    6 burst_complete uint8 | 7 padding uint8 | 8 offset uint32 | 12 data[239]
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.service import Output, addressed_to_us

PAYLOAD_LEN = 251
HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, padding, offset
DATA_LEN = PAYLOAD_LEN - HEADER.size  # 239

# Opcodes (MAVFTP spec)
OP_NONE = 0
OP_TERMINATE_SESSION = 1
OP_RESET_SESSIONS = 2
OP_LIST_DIRECTORY = 3
OP_OPEN_FILE_RO = 4
OP_READ_FILE = 5
OP_BURST_READ_FILE = 15
OP_ACK = 128
OP_NAK = 129

# NAK error codes (data[0])
ERR_FAIL = 1
ERR_UNKNOWN_COMMAND = 7
ERR_FILE_NOT_FOUND = 10


@dataclass(frozen=True)
class FtpHeader:
    """The decoded MAVFTP header plus the ``size`` bytes of data."""

    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes


def parse_payload(payload: Sequence[int] | bytes) -> FtpHeader:
    """FILE_TRANSFER_PROTOCOL.payload (list of ints or bytes; short payloads are zero padded)."""
    raw = bytes(payload[:PAYLOAD_LEN]).ljust(PAYLOAD_LEN, b"\0")
    seq, session, opcode, size, req_opcode, burst, _pad, offset = HEADER.unpack_from(raw)
    data = raw[HEADER.size: HEADER.size + min(size, DATA_LEN)]
    return FtpHeader(seq, session, opcode, size, req_opcode, burst, offset, data)


def build_payload(h: FtpHeader) -> list[int]:
    """FtpHeader -> the 251 payload ints pymavlink wants."""
    head = HEADER.pack(h.seq & 0xFFFF, h.session, h.opcode, h.size, h.req_opcode, h.burst_complete, 0,
                       h.offset)
    return list((head + h.data[:DATA_LEN]).ljust(PAYLOAD_LEN, b"\0"))


class FtpResponder:
    """Answers every MAVFTP request addressed to (sysid, compid) with an immediate ACK or NAK."""

    def __init__(self, *, sysid: int, compid: int) -> None:
        self.sysid, self.compid = sysid, compid

    def handle(self, frame: Frame, now_s: float) -> Output:
        if frame.name != "FILE_TRANSFER_PROTOCOL":
            return Output()
        msg = frame.msg
        if msg.target_network != 0 or not addressed_to_us(msg.target_system, msg.target_component,
                                                          self.sysid, self.compid):
            return Output()
        req = parse_payload(msg.payload)
        if req.opcode in (OP_ACK, OP_NAK):  # a reply, not a request: never answer it (no ping-pong)
            return Output()
        return Output(messages=[self._reply(frame, req)])

    @staticmethod
    def _reply(frame: Frame, req: FtpHeader) -> MAVLinkMessage:
        if req.opcode in (OP_TERMINATE_SESSION, OP_RESET_SESSIONS):
            opcode, data = OP_ACK, b""
        elif req.opcode == OP_OPEN_FILE_RO:
            opcode, data = OP_NAK, bytes([ERR_FILE_NOT_FOUND])
        else:
            opcode, data = OP_NAK, bytes([ERR_UNKNOWN_COMMAND])
        rep = FtpHeader(seq=(req.seq + 1) & 0xFFFF, session=req.session, opcode=opcode, size=len(data),
                        req_opcode=req.opcode, burst_complete=0, offset=0, data=data)
        return mav.MAVLink_file_transfer_protocol_message(0, frame.src_system, frame.src_component,
                                                          build_payload(rep))
