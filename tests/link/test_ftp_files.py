"""link.ftp serving files read-only and link.ftp_client downloading them, sans-IO, with and without loss."""

from __future__ import annotations

import random
import struct

import pytest

from link.codec import Codec, Frame
from link.dialect import mav
from link.ftp import (
    BURST_BYTES,
    DATA_LEN,
    ERR_EOF,
    ERR_FILE_NOT_FOUND,
    ERR_INVALID_SESSION,
    ERR_NO_SESSIONS_AVAILABLE,
    ERR_UNKNOWN_COMMAND,
    MAX_SESSIONS,
    OP_ACK,
    OP_BURST_READ_FILE,
    OP_LIST_DIRECTORY,
    OP_NAK,
    OP_OPEN_FILE_RO,
    OP_READ_FILE,
    OP_TERMINATE_SESSION,
    FtpHeader,
    FtpResponder,
    build_payload,
    parse_payload,
)
from link.ftp_client import RETRIES, FtpDone, FtpDownload, FtpFailed

FILE = bytes(random.Random(1).randrange(256) for _ in range(50_000))  # > BURST_BYTES: two bursts
FILES = {"etc/extras/p.json.xz": FILE, "small": b"hello"}


def req(opcode: int, seq: int = 1, session: int = 0, data: bytes = b"", offset: int = 0, size: int | None = None,
        src: tuple[int, int] = (255, 190)) -> Frame:
    h = FtpHeader(seq, session, opcode, len(data) if size is None else size, 0, 0, offset, data)
    msg = mav.MAVLink_file_transfer_protocol_message(0, 1, 1, build_payload(h))
    (f,) = Codec(sysid=1, compid=1).decode(Codec(sysid=src[0], compid=src[1]).encode(msg))
    return f


def replies(ftp: FtpResponder, frame: Frame, now_s: float = 0.0) -> list[FtpHeader]:
    return [parse_payload(m.payload) for m in ftp.handle(frame, now_s).messages]


def test_open_read_burst_eof_terminate() -> None:
    ftp = FtpResponder(sysid=1, compid=1, files={"/" + k: v for k, v in FILES.items()})
    (op,) = replies(ftp, req(OP_OPEN_FILE_RO, seq=10, data=b"/etc/extras/p.json.xz\0"))  # a leading / is fine
    assert (op.opcode, op.req_opcode, op.seq, op.size) == (OP_ACK, OP_OPEN_FILE_RO, 11, 4)
    assert struct.unpack("<I", op.data) == (len(FILE),)
    s = op.session
    (rd,) = replies(ftp, req(OP_READ_FILE, seq=11, session=s, offset=100, size=50))
    assert (rd.opcode, rd.offset, rd.data) == (OP_ACK, 100, FILE[100:150])
    burst = replies(ftp, req(OP_BURST_READ_FILE, seq=12, session=s, offset=0))
    assert all(b.opcode == OP_ACK and b.req_opcode == OP_BURST_READ_FILE for b in burst)
    assert [b.seq for b in burst] == list(range(13, 13 + len(burst)))
    assert [b.burst_complete for b in burst] == [0] * (len(burst) - 1) + [1]
    got = b"".join(b.data for b in burst)
    assert FILE.startswith(got) and BURST_BYTES <= len(got) < BURST_BYTES + DATA_LEN
    rest = replies(ftp, req(OP_BURST_READ_FILE, seq=99, session=s, offset=len(got)))
    assert got + b"".join(b.data for b in rest) == FILE and rest[-1].burst_complete == 1
    (eof,) = replies(ftp, req(OP_BURST_READ_FILE, seq=120, session=s, offset=len(FILE)))
    assert (eof.opcode, eof.data) == (OP_NAK, bytes([ERR_EOF]))
    (t,) = replies(ftp, req(OP_TERMINATE_SESSION, seq=121, session=s))
    assert t.opcode == OP_ACK
    (gone,) = replies(ftp, req(OP_READ_FILE, seq=122, session=s))
    assert (gone.opcode, gone.data) == (OP_NAK, bytes([ERR_INVALID_SESSION]))


def test_refusals_unchanged_for_what_is_not_served() -> None:
    ftp = FtpResponder(sysid=1, compid=1, files=FILES)
    (nf,) = replies(ftp, req(OP_OPEN_FILE_RO, data=b"@PARAM/param.pck\0"))  # MAVProxy falls back at once
    assert (nf.opcode, nf.data) == (OP_NAK, bytes([ERR_FILE_NOT_FOUND]))
    (ls,) = replies(ftp, req(OP_LIST_DIRECTORY, data=b"/\0"))
    assert (ls.opcode, ls.data) == (OP_NAK, bytes([ERR_UNKNOWN_COMMAND]))


def test_sessions_are_bounded_reused_by_a_resend_and_expire() -> None:
    ftp = FtpResponder(sysid=1, compid=1, files=FILES)
    first = replies(ftp, req(OP_OPEN_FILE_RO, data=b"small\0", src=(255, 1)))[0]
    again = replies(ftp, req(OP_OPEN_FILE_RO, data=b"small\0", src=(255, 1)))[0]  # its ACK was lost
    assert again.opcode == OP_ACK and again.session == first.session
    for c in range(2, MAX_SESSIONS + 1):
        assert replies(ftp, req(OP_OPEN_FILE_RO, data=b"small\0", src=(255, c)))[0].opcode == OP_ACK
    (full,) = replies(ftp, req(OP_OPEN_FILE_RO, data=b"small\0", src=(255, 99)))
    assert (full.opcode, full.data) == (OP_NAK, bytes([ERR_NO_SESSIONS_AVAILABLE]))
    # another requester cannot read someone else's session
    (other,) = replies(ftp, req(OP_READ_FILE, session=first.session, src=(255, 99)))
    assert other.data == bytes([ERR_INVALID_SESSION])
    (later,) = replies(ftp, req(OP_OPEN_FILE_RO, data=b"small\0", src=(255, 99)), now_s=11.0)  # idle ones dropped
    assert later.opcode == OP_ACK


def _download(path: str, files: dict[str, bytes], drop: float = 0.0, seed: int = 0,
              steps: int = 20_000) -> tuple[list[object], FtpDownload]:
    """Client and responder in lock-step, ``drop`` of the server's replies lost; 10 ms per step."""
    rng = random.Random(seed)
    ftp = FtpResponder(sysid=1, compid=1, files=files)
    dl = FtpDownload(path, sysid=255, compid=190, target_system=1, target_component=1)
    gcs, veh = Codec(sysid=255, compid=190), Codec(sysid=1, compid=1)
    rx_v, rx_g = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    events: list[object] = []
    now = 0.0
    out = dl.start(now)
    for _ in range(steps):
        events += out.events
        if dl.done:
            break
        back = []
        for m in out.messages:
            for f in rx_v.decode(gcs.encode(m)):
                back += ftp.handle(f, now).messages
        out = dl.poll(now)
        for m in back:
            if rng.random() >= drop:
                for f in rx_g.decode(veh.encode(m)):
                    out.extend(dl.handle(f, now))
        now += 0.01
    return events, dl


@pytest.mark.parametrize(("drop", "seed"), [(0.0, 0), (0.1, 1), (0.3, 2)])
def test_download_is_exact_under_loss(drop: float, seed: int) -> None:
    events, dl = _download("etc/extras/p.json.xz", FILES, drop, seed)
    assert [type(e) for e in events] == [FtpDone] and events[0].data == FILE  # type: ignore[attr-defined]
    if drop:
        assert dl.requests_out > 4  # gaps were asked for again


def test_download_failures_are_one_event_with_the_reason() -> None:
    (nak,), _ = _download("nope", FILES)
    assert isinstance(nak, FtpFailed) and nak.reason == "nope: NAK FileNotFound"
    (silent,), dl = _download("small", FILES, drop=1.0)
    assert isinstance(silent, FtpFailed) and f"after {RETRIES} re-sends" in silent.reason
    (empty,), _ = _download("empty", {"empty": b""})
    assert isinstance(empty, FtpDone) and empty.data == b""


def test_replies_from_elsewhere_are_ignored() -> None:
    dl = FtpDownload("small", sysid=255, compid=190, target_system=1, target_component=1)
    dl.start(0.0)
    h = FtpHeader(2, 0, OP_NAK, 1, OP_OPEN_FILE_RO, 0, 0, bytes([ERR_FILE_NOT_FOUND]))
    msg = mav.MAVLink_file_transfer_protocol_message(0, 255, 190, build_payload(h))
    (f,) = Codec(sysid=255, compid=190).decode(Codec(sysid=1, compid=2).encode(msg))  # component 2, not 1
    assert dl.handle(f, 0.0).events == [] and not dl.done
