"""Download one file over MAVLink FTP (sans-IO): OpenFileRO, BurstReadFile with gaps filled, TerminateSession.

``FtpDownload(path, ...)``: ``start(now_s)``, then ``handle(frame, now_s)`` for every frame and ``poll(now_s)``
for its timers, each returning an ``Output``; the end is one event, ``FtpDone(path, data)`` or
``FtpFailed(path, reason)``. The file is read in bursts (the server streams ACKs of up to 239 bytes from an
offset, PX4 ~35 kB per burst); when a burst ends (``burst_complete``, NAK EOF, or ``REPLY_S`` of silence) the
next one starts at the first byte still missing, so lost frames are fetched again. A request that gets no
answer is re-sent up to ``RETRIES`` times in a row (any new data resets the count); then it fails, as it does
on a NAK (FileNotFound, ...) or a file larger than ``MAX_SIZE``. Replies are taken only from the target
component and addressed to us; opens and terminations only with the sequence number they answer.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from link.codec import Frame
from link.dialect import mav
from link.ftp import (
    DATA_LEN,
    ERR_EOF,
    ERROR_NAMES,
    OP_ACK,
    OP_BURST_READ_FILE,
    OP_NAK,
    OP_OPEN_FILE_RO,
    OP_TERMINATE_SESSION,
    FtpHeader,
    build_payload,
    parse_payload,
)
from link.service import Output

#: s without a reply before a request is re-sent
REPLY_S = 0.5
#: re-sends in a row without progress before giving up
RETRIES = 6
#: the largest file taken, bytes
MAX_SIZE = 16 * 1024 * 1024


@dataclass(frozen=True)
class FtpDone:
    path: str
    data: bytes


@dataclass(frozen=True)
class FtpFailed:
    path: str
    reason: str


class FtpDownload:
    """One file from (target_system, target_component), as (sysid, compid)."""

    def __init__(self, path: str, *, sysid: int, compid: int, target_system: int, target_component: int,
                 seq: int = 0) -> None:
        self.path = path
        self.sysid, self.compid = sysid, compid
        self.target = (target_system, target_component)
        self._seq = seq & 0xFFFF
        self._state = "idle"  # idle, open, read, done
        self._session = 0
        self._size = 0
        self._data = bytearray()
        self._have = bytearray()  # 1 per byte received
        self._sent_s = 0.0
        self._last_rx_s = 0.0
        self._tries = 0
        self._pending: FtpHeader | None = None
        self._burst_gap = -1  # the offset the last burst was asked from
        self.frames_in = 0  # FTP replies taken (for tests and reports)
        self.requests_out = 0

    @property
    def done(self) -> bool:
        return self._state == "done"

    @property
    def progress(self) -> tuple[int, int]:
        """(bytes received, file size; 0 before the open is answered)."""
        return (self._have.count(1) if self._size else 0), self._size

    def start(self, now_s: float) -> Output:
        self._state = "open"
        path = self.path.encode()[: DATA_LEN - 1] + b"\0"
        return self._send(FtpHeader(0, 0, OP_OPEN_FILE_RO, len(path), 0, 0, 0, path), now_s)

    def handle(self, frame: Frame, now_s: float) -> Output:
        if frame.name != "FILE_TRANSFER_PROTOCOL" or self._state not in ("open", "read"):
            return Output()
        m = frame.msg
        if ((frame.src_system, frame.src_component) != self.target or m.target_system != self.sysid
                or m.target_component != self.compid):
            return Output()
        rep = parse_payload(m.payload)
        if rep.opcode not in (OP_ACK, OP_NAK):
            return Output()
        if self._state == "open":
            return self._on_open(rep, now_s)
        return self._on_read(rep, now_s)

    def poll(self, now_s: float) -> Output:
        if self._state not in ("open", "read") or self._pending is None:
            return Output()
        quiet_s = now_s - max(self._sent_s, self._last_rx_s)
        if quiet_s < REPLY_S:
            return Output()
        if self._state == "read" and self._last_rx_s > self._sent_s:  # a burst went quiet: on from the first gap
            return self._next_burst(now_s)
        self._tries += 1
        if self._tries > RETRIES:
            what = "open" if self._state == "open" else "read"
            return self._fail(f"no answer to the {what} of {self.path} after {RETRIES} re-sends", now_s)
        pending = self._pending
        return self._send(pending, now_s, resend=True)

    # ------------------------------------------------------------------ replies
    def _on_open(self, rep: FtpHeader, now_s: float) -> Output:
        if rep.req_opcode != OP_OPEN_FILE_RO or rep.seq != (self._seq + 1) & 0xFFFF:
            return Output()
        if rep.opcode == OP_NAK:
            return self._fail(f"{self.path}: {_nak_text(rep)}", now_s, terminate=False)
        if rep.size < 4:
            return self._fail(f"{self.path}: the open's ACK carries no file size", now_s, terminate=False)
        (size,) = struct.unpack_from("<I", rep.data)
        self._session = rep.session
        if size > MAX_SIZE:
            return self._fail(f"{self.path}: {size} bytes is larger than {MAX_SIZE}", now_s)
        self.frames_in += 1
        self._size = size
        self._data = bytearray(size)
        self._have = bytearray(size)
        self._state = "read"
        self._tries = 0
        if size == 0:
            return self._finish(now_s)
        return self._burst_from(0, now_s)

    def _on_read(self, rep: FtpHeader, now_s: float) -> Output:
        if rep.req_opcode != OP_BURST_READ_FILE or rep.session != self._session:
            return Output()
        self.frames_in += 1
        self._last_rx_s = now_s
        if rep.opcode == OP_NAK:
            if rep.data[:1] == bytes([ERR_EOF]):
                return self._next_burst(now_s)
            return self._fail(f"{self.path}: {_nak_text(rep)}", now_s)
        end = rep.offset + rep.size
        if rep.size > DATA_LEN or end > self._size:
            return self._fail(f"{self.path}: the server sent bytes {rep.offset}..{end} of a {self._size}-byte "
                              "file", now_s)
        if rep.size and self._have[rep.offset:end].count(0):
            self._data[rep.offset:end] = rep.data
            self._have[rep.offset:end] = b"\1" * rep.size
            self._tries = 0
        if rep.size == 0 or rep.burst_complete:
            return self._next_burst(now_s)
        return Output()

    # ------------------------------------------------------------------ helpers
    def _next_burst(self, now_s: float) -> Output:
        gap = self._have.find(0)
        if gap < 0:
            return self._finish(now_s)
        if gap == self._burst_gap:  # the last burst brought nothing new at its start
            self._tries += 1
            if self._tries > RETRIES:
                return self._fail(f"{self.path}: no progress at byte {gap} after {RETRIES} bursts", now_s)
        return self._burst_from(gap, now_s)

    def _burst_from(self, offset: int, now_s: float) -> Output:
        self._burst_gap = offset
        return self._send(FtpHeader(0, self._session, OP_BURST_READ_FILE, 0, 0, 0, offset, b""), now_s)

    def _finish(self, now_s: float) -> Output:
        out = self._terminate(now_s)
        out.events.append(FtpDone(self.path, bytes(self._data)))
        return out

    def _fail(self, reason: str, now_s: float, *, terminate: bool = True) -> Output:
        out = self._terminate(now_s) if terminate else Output()
        self._state = "done"
        out.events.append(FtpFailed(self.path, reason))
        return out

    def _terminate(self, now_s: float) -> Output:
        """TerminateSession, sent once and not awaited (the server drops idle sessions anyway)."""
        self._state = "done"
        self._pending = None
        return self._send(FtpHeader(0, self._session, OP_TERMINATE_SESSION, 0, 0, 0, 0, b""), now_s, track=False)

    def _send(self, h: FtpHeader, now_s: float, *, resend: bool = False, track: bool = True) -> Output:
        if not resend:
            self._seq = (self._seq + 1) & 0xFFFF
        h = FtpHeader(self._seq, h.session, h.opcode, h.size, h.req_opcode, h.burst_complete, h.offset, h.data)
        if track:
            self._pending = h
            self._sent_s = now_s
        self.requests_out += 1
        return Output(messages=[mav.MAVLink_file_transfer_protocol_message(0, *self.target, build_payload(h))])


def _nak_text(rep: FtpHeader) -> str:
    code = rep.data[0] if rep.data else -1
    return f"NAK {ERROR_NAMES.get(code, str(code))}"
