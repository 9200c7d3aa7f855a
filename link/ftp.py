"""A minimal, read-only MAVFTP responder: a few files held in memory, everything else refused at once.

MAVProxy first tries to fetch ``@PARAM/param.pck`` over FILE_TRANSFER_PROTOCOL and, if the vehicle stays
silent, retries for about 11 s before it sends PARAM_REQUEST_LIST (docs/clients.md §3F), so whatever we do
not serve is refused at once. The files given (``files``: path -> bytes, the component metadata of
``link.metadata_server``) are read with OpenFileRO (ACK with the size as uint32), ReadFile and BurstReadFile
(PX4's behaviour: a burst streams ACKs from the offset, ``burst_complete`` set on the last one or after
``BURST_BYTES``; at the end of the file NAK EOF); TerminateSession and ResetSessions close sessions. A path is
matched without its leading ``/`` (``mftp://etc/extras/x`` names ``etc/extras/x``). OpenFileRO of anything
else gets NAK FileNotFound; every other opcode (writes, ListDirectory, CRC) NAK UnknownCommand. At most
``MAX_SESSIONS`` sessions, each dropped after ``SESSION_IDLE_S`` unused; a requester that re-sends an
OpenFileRO (its ACK was lost) gets its open session again. No file system, no timers, no events.

FILE_TRANSFER_PROTOCOL.payload (251 bytes), little-endian::

    0 seq uint16 | 2 session uint8 | 3 opcode uint8 | 4 size uint8 | 5 req_opcode uint8
    6 burst_complete uint8 | 7 padding uint8 | 8 offset uint32 | 12 data[239]
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from link.codec import Frame
from link.dialect import mav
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
OP_CALC_FILE_CRC32 = 14
OP_ACK = 128
OP_NAK = 129

# NAK error codes (data[0])
ERR_FAIL = 1
ERR_INVALID_DATA_SIZE = 3
ERR_INVALID_SESSION = 4
ERR_NO_SESSIONS_AVAILABLE = 5
ERR_EOF = 6
ERR_UNKNOWN_COMMAND = 7
ERR_FILE_NOT_FOUND = 10
#: NAK error code -> name (the MAVFTP spec's)
ERROR_NAMES = {0: "None", 1: "Fail", 2: "FailErrno", 3: "InvalidDataSize", 4: "InvalidSession",
               5: "NoSessionsAvailable", 6: "EOF", 7: "UnknownCommand", 8: "FileExists", 9: "FileProtected",
               10: "FileNotFound"}

MAX_SESSIONS = 4
SESSION_IDLE_S = 10.0
#: bytes streamed per BurstReadFile before ``burst_complete`` (PX4 streams ~35 kB per burst)
BURST_BYTES = 35_000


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


@dataclass
class _Session:
    path: str
    peer: tuple[int, int]
    used_s: float


def _path(data: bytes) -> str:
    return data.split(b"\0", 1)[0].decode("utf-8", errors="replace").lstrip("/")


class FtpResponder:
    """Answers every MAVFTP request addressed to (sysid, compid); serves ``files`` read-only (module docstring)."""

    def __init__(self, *, sysid: int, compid: int, files: Mapping[str, bytes] | None = None) -> None:
        self.sysid, self.compid = sysid, compid
        self.files: dict[str, bytes] = {k.lstrip("/"): v for k, v in (files or {}).items()}
        self._sessions: dict[int, _Session] = {}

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
        peer = (frame.src_system, frame.src_component)
        replies = self._answer(req, peer, now_s)
        return Output(messages=[mav.MAVLink_file_transfer_protocol_message(0, *peer, build_payload(r))
                                for r in replies])

    def _answer(self, req: FtpHeader, peer: tuple[int, int], now_s: float) -> list[FtpHeader]:
        op = req.opcode
        if op == OP_TERMINATE_SESSION:
            self._sessions.pop(req.session, None)
            return [self._ack(req)]
        if op == OP_RESET_SESSIONS:
            self._sessions.clear()
            return [self._ack(req)]
        if op == OP_OPEN_FILE_RO:
            return [self._open(req, peer, now_s)]
        if op in (OP_READ_FILE, OP_BURST_READ_FILE):
            s = self._sessions.get(req.session)
            if s is None or s.peer != peer:
                return [self._nak(req, ERR_INVALID_SESSION)]
            s.used_s = now_s
            data = self.files[s.path]
            if req.offset >= len(data):
                return [self._nak(req, ERR_EOF)]
            if op == OP_READ_FILE:
                n = req.size if 0 < req.size <= DATA_LEN else DATA_LEN
                return [self._ack(req, data[req.offset: req.offset + n], offset=req.offset)]
            return self._burst(req, data)
        return [self._nak(req, ERR_UNKNOWN_COMMAND)]

    def _open(self, req: FtpHeader, peer: tuple[int, int], now_s: float) -> FtpHeader:
        path = _path(req.data)
        if path not in self.files:
            return self._nak(req, ERR_FILE_NOT_FOUND)
        for sid, s in list(self._sessions.items()):
            if now_s - s.used_s > SESSION_IDLE_S:
                del self._sessions[sid]
            elif s.peer == peer and s.path == path:  # the same open again: its ACK was lost
                s.used_s = now_s
                return self._ack(req, struct.pack("<I", len(self.files[path])), session=sid)
        free = next((i for i in range(MAX_SESSIONS) if i not in self._sessions), None)
        if free is None:
            return self._nak(req, ERR_NO_SESSIONS_AVAILABLE)
        self._sessions[free] = _Session(path, peer, now_s)
        return self._ack(req, struct.pack("<I", len(self.files[path])), session=free)

    def _burst(self, req: FtpHeader, data: bytes) -> list[FtpHeader]:
        out: list[FtpHeader] = []
        offset = req.offset
        end = min(len(data), req.offset + BURST_BYTES)
        while offset < end:
            chunk = data[offset: offset + DATA_LEN]
            out.append(FtpHeader(seq=(req.seq + 1 + len(out)) & 0xFFFF, session=req.session, opcode=OP_ACK,
                                 size=len(chunk), req_opcode=OP_BURST_READ_FILE, burst_complete=0, offset=offset,
                                 data=chunk))
            offset += len(chunk)
        last = out[-1]
        out[-1] = FtpHeader(last.seq, last.session, last.opcode, last.size, last.req_opcode, 1, last.offset,
                            last.data)
        return out

    @staticmethod
    def _ack(req: FtpHeader, data: bytes = b"", *, session: int | None = None, offset: int = 0) -> FtpHeader:
        return FtpHeader(seq=(req.seq + 1) & 0xFFFF, session=req.session if session is None else session,
                         opcode=OP_ACK, size=len(data), req_opcode=req.opcode, burst_complete=0, offset=offset,
                         data=data)

    @staticmethod
    def _nak(req: FtpHeader, error: int) -> FtpHeader:
        return FtpHeader(seq=(req.seq + 1) & 0xFFFF, session=req.session, opcode=OP_NAK, size=1,
                         req_opcode=req.opcode, burst_complete=0, offset=0, data=bytes([error]))
