"""The MAVFTP responder without files: NAK/ACK at once, seq + 1, addressed back to the requester."""

from __future__ import annotations

import struct

import pytest

from link.codec import Codec
from link.dialect import mav
from link.ftp import (
    ERR_FILE_NOT_FOUND,
    ERR_INVALID_SESSION,
    ERR_UNKNOWN_COMMAND,
    OP_ACK,
    OP_LIST_DIRECTORY,
    OP_NAK,
    OP_OPEN_FILE_RO,
    OP_READ_FILE,
    OP_RESET_SESSIONS,
    OP_TERMINATE_SESSION,
    FtpHeader,
    FtpResponder,
    build_payload,
    parse_payload,
)
from link.service import Output
from tests.link.helpers import ConnectionPair, Endpoint


def request(opcode: int, seq: int = 41, session: int = 0, data: bytes = b"",
            target: tuple[int, int, int] = (0, 1, 1)) -> object:
    raw = struct.pack("<HBBBBBBI", seq, session, opcode, len(data), 0, 0, 0, 0) + data
    return mav.MAVLink_file_transfer_protocol_message(*target, list(raw.ljust(251, b"\0")))


def exchange(msg: object) -> tuple[list, FtpResponder]:
    """Send ``msg`` from the GCS (255/190) to a vehicle (1/1) with a responder; the frames the GCS got."""
    ftp = FtpResponder(sysid=1, compid=1)
    pair = ConnectionPair(Endpoint(Codec(sysid=1, compid=1), [ftp]),
                          Endpoint(Codec(sysid=255, compid=190), []))
    pair.send("b", Output(messages=[msg]))
    pair.pump(0.0)
    assert pair.sides["a"].events == []
    return pair.sides["b"].received, ftp


def test_open_file_ro_gets_nak_file_not_found() -> None:
    rx, _ = exchange(request(OP_OPEN_FILE_RO, seq=41, data=b"@PARAM/param.pck?withdefaults=1\0"))
    assert [f.name for f in rx] == ["FILE_TRANSFER_PROTOCOL"]
    msg = rx[0].msg
    assert (msg.target_network, msg.target_system, msg.target_component) == (0, 255, 190)
    assert (rx[0].src_system, rx[0].src_component) == (1, 1)
    rep = parse_payload(msg.payload)
    assert (rep.seq, rep.opcode, rep.req_opcode, rep.size, rep.data, rep.offset) == (
        42, OP_NAK, OP_OPEN_FILE_RO, 1, bytes([ERR_FILE_NOT_FOUND]), 0)
    assert list(msg.payload[:13]) == [42, 0, 0, 129, 1, 4, 0, 0, 0, 0, 0, 0, 10]


@pytest.mark.parametrize("opcode", [0, OP_LIST_DIRECTORY, 6, 14, 42])
def test_other_requests_get_nak_unknown_command(opcode: int) -> None:
    rx, _ = exchange(request(opcode, seq=7, session=3))
    rep = parse_payload(rx[0].msg.payload)
    assert (rep.seq, rep.session, rep.opcode, rep.req_opcode, rep.size, rep.data) == (
        8, 3, OP_NAK, opcode, 1, bytes([ERR_UNKNOWN_COMMAND]))
    assert ERR_UNKNOWN_COMMAND == 7


@pytest.mark.parametrize("opcode", [OP_READ_FILE, 15])
def test_reads_without_an_open_session_get_nak_invalid_session(opcode: int) -> None:
    rx, _ = exchange(request(opcode, seq=7, session=3))
    rep = parse_payload(rx[0].msg.payload)
    assert (rep.seq, rep.opcode, rep.req_opcode, rep.data) == (8, OP_NAK, opcode, bytes([ERR_INVALID_SESSION]))


@pytest.mark.parametrize("opcode", [OP_TERMINATE_SESSION, OP_RESET_SESSIONS])
def test_terminate_and_reset_get_ack(opcode: int) -> None:
    rx, _ = exchange(request(opcode, seq=100, session=2))
    msg = rx[0].msg
    rep = parse_payload(msg.payload)
    assert (rep.seq, rep.session, rep.opcode, rep.req_opcode, rep.size, rep.data) == (
        101, 2, OP_ACK, opcode, 0, b"")
    assert (msg.target_system, msg.target_component) == (255, 190)


def test_seq_wraps_at_16_bits() -> None:
    rx, _ = exchange(request(OP_LIST_DIRECTORY, seq=0xFFFF))
    assert parse_payload(rx[0].msg.payload).seq == 0


@pytest.mark.parametrize("target", [(0, 2, 1), (0, 1, 2), (1, 1, 1), (0, 2, 0)])
def test_ignores_other_targets(target: tuple[int, int, int]) -> None:
    ftp = FtpResponder(sysid=1, compid=1)
    frame = _frame(request(OP_OPEN_FILE_RO, target=target))
    assert ftp.handle(frame, 0.0) == Output()


def test_answers_broadcast_component() -> None:
    ftp = FtpResponder(sysid=1, compid=1)
    out = ftp.handle(_frame(request(OP_OPEN_FILE_RO, target=(0, 1, 0))), 0.0)
    assert len(out.messages) == 1 and parse_payload(out.messages[0].payload).req_opcode == OP_OPEN_FILE_RO


@pytest.mark.parametrize("opcode", [OP_ACK, OP_NAK])
def test_never_answers_replies(opcode: int) -> None:
    ftp = FtpResponder(sysid=1, compid=1)
    assert ftp.handle(_frame(request(opcode)), 0.0) == Output()


def test_ignores_other_messages() -> None:
    ftp = FtpResponder(sysid=1, compid=1)
    assert ftp.handle(_frame(mav.MAVLink_param_request_list_message(1, 1)), 0.0) == Output()


def test_payload_round_trip() -> None:
    h = FtpHeader(seq=513, session=4, opcode=OP_READ_FILE, size=3, req_opcode=0, burst_complete=1,
                  offset=0x01020304, data=b"abc")
    payload = build_payload(h)
    assert len(payload) == 251 and payload[:15] == [1, 2, 4, 5, 3, 0, 1, 0, 4, 3, 2, 1, 97, 98, 99]
    assert parse_payload(payload) == h
    assert parse_payload(bytes(payload[:20])) == h  # short payloads are zero padded


def _frame(msg: object) -> object:
    (frame,) = Codec(sysid=1, compid=1).decode(Codec(sysid=255, compid=190).encode(msg))
    return frame
