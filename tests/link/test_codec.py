"""The codec: our sequence numbers, MAVLink 2 framing, robust decoding and its counters."""

from __future__ import annotations

import os

import pytest

from link.codec import Codec
from link.dialect import mav


def heartbeat() -> object:
    return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 1, 0, 3, 3)


def test_sequence_numbers_and_header() -> None:
    a, b = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    frames = [f for _ in range(300) for f in b.decode(a.encode(heartbeat()))]
    assert [f.seq for f in frames] == [i % 256 for i in range(300)]
    assert {(f.src_system, f.src_component, f.name, f.msg_id) for f in frames} == {(1, 1, "HEARTBEAT", 0)}
    assert frames[0].raw[0] == 0xFD  # MAVLink 2 magic
    assert a.stats.frames_out == 300 and b.stats.frames_in == 300


def test_stream_decoding_across_chunk_boundaries() -> None:
    a, b = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    data = b"".join(a.encode(heartbeat()) for _ in range(5))
    out = [f for i in range(0, len(data), 7) for f in b.decode(data[i:i + 7])]
    assert len(out) == 5


def test_bad_crc_and_garbage_are_counted_and_dropped() -> None:
    a, b = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    bad = bytearray(a.encode(heartbeat()))
    bad[-1] ^= 0xFF  # CRC
    assert b.decode_datagram(bytes(bad)) == []
    assert b.stats.bad >= 1
    for _ in range(100):
        b.decode_datagram(os.urandom(200))
    assert len(b.decode_datagram(a.encode(heartbeat()))) == 1  # still decodes the next good datagram


def test_truncated_datagram_does_not_swallow_the_next() -> None:
    a, b = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    frame = a.encode(heartbeat())
    assert b.decode_datagram(frame[:-4]) == []
    assert len(b.decode_datagram(a.encode(heartbeat()))) == 1
    assert b.stats.bad == 1 and b.pending_bytes == 0


def test_bad_ids() -> None:
    with pytest.raises(ValueError, match="sysid"):
        Codec(sysid=0, compid=1)
