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


def _stream(a: Codec, n: int) -> list[bytes]:
    return [a.encode(mav.MAVLink_hil_actuator_controls_message(i, [0.1 * (i % 10)] * 16, 129, 1)) for i in range(n)]


def test_a_frame_that_lost_bytes_does_not_swallow_the_next() -> None:
    """A stream (TCP, serial) that drops bytes in one frame: that frame is bad, the one behind it decodes."""
    a, b = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    f = _stream(a, 3)
    got = b.decode(f[0][:30] + f[1] + f[2])  # frame 0 lost its last bytes
    assert [m.msg.time_usec for m in got] == [1, 2]
    assert b.stats.bad == 1 and b.pending_bytes == 0


def test_garbage_runs_between_frames_count_once_each() -> None:
    a, b = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    f = _stream(a, 3)
    got = b.decode(b"\x00\x01\x02" + f[0] + b"xyz" + f[1] + f[2])
    assert [m.msg.time_usec for m in got] == [0, 1, 2]
    assert b.stats.bad == 2 and b.stats.frames_in == 3


def test_random_chunking_and_noise_never_lose_an_intact_frame() -> None:
    rng = __import__("random").Random(7)
    a, b = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    frames = _stream(a, 400)
    data = bytearray()
    kept = []
    for i, f in enumerate(frames):
        if rng.random() < 0.1:
            data += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))  # noise between frames
        if rng.random() < 0.05:
            data += f[: rng.randrange(1, len(f))]  # a frame cut short
            continue
        data += f
        kept.append(i)
    got, pos = [], 0
    while pos < len(data):
        step = rng.randrange(1, 300)
        got += b.decode(bytes(data[pos:pos + step]))
        pos += step
    times = [m.msg.time_usec for m in got]
    assert set(kept) <= set(times)  # noise may, rarely, hold a valid-looking frame: never one of ours lost
    assert b.stats.bad > 0


def test_mavlink1_signed_and_unknown_frames() -> None:
    b = Codec(sysid=255, compid=190)
    from pymavlink.dialects.v10 import common as mav1

    frame_v1 = mav1.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(mav1.MAVLink(None, srcSystem=7, srcComponent=1))
    signer = mav.MAVLink(None, srcSystem=9, srcComponent=1)
    signer.signing.secret_key = bytes(32)
    signer.signing.link_id = 1
    signer.signing.sign_outgoing = True
    signed = heartbeat().pack(signer)
    assert signed[2] & 0x01  # signed
    unknown = bytearray(Codec(sysid=3, compid=1).encode(heartbeat()))
    unknown[7:10] = (60000).to_bytes(3, "little")  # an id no dialect of ours knows
    got = b.decode(frame_v1 + signed + bytes(unknown))
    assert [(f.src_system, f.name) for f in got] == [(7, "HEARTBEAT"), (9, "HEARTBEAT")]
    assert got[0].raw[0] == 0xFE and got[1].raw == signed
    assert b.stats.unknown == 1 and b.stats.dropped_by_id == {60000: 1} and b.stats.bad == 0
    # not returned, but kept until the next decode: its header still counts for the sender's sequence
    assert [(f.src_system, f.msg_id, f.raw) for f in b.unknown_frames] == [(3, 60000, bytes(unknown))]
    b.decode(frame_v1)
    assert b.unknown_frames == []


@pytest.mark.parametrize("junk", [b"\xfd", b"\xfd\xff", b"\xfe\xf0", b"\xfd\x10\x00", b"abc\xfd", b"\xfd\xfd\xfe"])
def test_a_stray_marker_in_a_datagram_does_not_swallow_the_frames_behind_it(junk: bytes) -> None:
    """Found by the fuzzer: a marker byte whose 'length' ran past the datagram's end hid every frame after it
    (frames never span datagrams, so that 'frame' can never complete)."""
    a, b = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    f = _stream(a, 2)
    got = b.decode_datagram(junk + f[0] + f[1])
    assert [m.msg.time_usec for m in got] == [0, 1]
    assert b.stats.bad >= 1 and b.pending_bytes == 0
    assert len(b.decode_datagram(f[0][:-3] + junk)) == 0 and b.pending_bytes == 0  # a cut frame: bad, nothing kept


def test_fuzzed_datagrams_never_hide_a_valid_frame_appended_to_them() -> None:
    """Any fuzz datagram followed by a valid frame: that frame is decoded. Not for two kinds, where the bytes
    are ambiguous to any decoder without the signing key: a signed frame whose signature is shorter than 13
    bytes (its CRC is valid, so the next 13 bytes are taken as its signature), and a mixed datagram whose
    last part is an unknown id (no CRC_EXTRA to check) whose length reaches the datagram's end."""
    from tests.fuzz.datagrams import Fuzzer

    fz, a, b = Fuzzer(3), Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    lost: dict[str, int] = {}
    for i in range(3000):
        kind, data = fz.datagram()
        good = a.encode(mav.MAVLink_hil_actuator_controls_message(10**9 + i, [0.0] * 16, 129, 1))
        times = [m.msg.time_usec for m in b.decode_datagram(data[:60_000] + good) if m.name == "HIL_ACTUATOR_CONTROLS"]
        if (10**9 + i) not in times:
            lost[kind] = lost.get(kind, 0) + 1
    assert set(lost) <= {"junk_signature", "mixed"} and sum(lost.values()) < 20, lost
