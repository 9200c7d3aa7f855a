"""MAVLink 2 signing core: keys, timestamps, sign/verify against pymavlink's own signing, and the policy."""

from __future__ import annotations

import hashlib
import stat

import pytest
from hypothesis import given
from hypothesis import strategies as st

from link.codec import Codec
from link.dialect import mav
from link.errors import LocalProtocolError, SigningError
from link.signing import (
    SIGNING_EPOCH_UNIX_S,
    Signer,
    SigningPolicy,
    frame_info,
    key_from_bytes,
    key_from_passphrase,
    load_key_file,
    sign,
    timestamp_from_unix,
    verify,
)

KEY = hashlib.sha256(b"test key").digest()
OTHER_KEY = hashlib.sha256(b"another key").digest()
NOW = 1_800_000_000.0  # a Unix time in 2027
NOW_TS = timestamp_from_unix(NOW)


def command_long() -> mav.MAVLink_command_long_message:
    return mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)


def pymavlink_signed(msg: mav.MAVLink_message, *, key: bytes = KEY, link_id: int = 0, timestamp: int = NOW_TS,
                     seq: int = 0, sysid: int = 255, compid: int = 190) -> bytes:
    """The reference: a frame signed by pymavlink's MAVLink object."""
    m = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    m.signing.secret_key = key
    m.signing.link_id = link_id
    m.signing.timestamp = timestamp
    m.signing.sign_outgoing = True
    m.seq = seq
    return bytes(msg.pack(m))


def unsigned(msg: mav.MAVLink_message, *, seq: int = 0, sysid: int = 255, compid: int = 190) -> bytes:
    m = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    m.seq = seq
    return bytes(msg.pack(m))


def pymavlink_accepts(frame: bytes, key: bytes) -> bool:
    rx = mav.MAVLink(None)
    rx.signing.secret_key = key
    try:
        rx.decode(bytearray(frame))
    except mav.MAVError:
        return False
    return True


# --- keys ---------------------------------------------------------------------------------------------------------

def test_key_from_raw_and_hex_agree() -> None:
    assert key_from_bytes(KEY) == KEY
    assert key_from_bytes(KEY.hex().encode() + b"\n") == KEY
    assert key_from_bytes(b"  " + KEY.hex().upper().encode() + b"\r\n") == KEY


@pytest.mark.parametrize("data, words", [
    (b"", "got 0 bytes"),
    (b"\x01" * 31, "got 31 bytes"),
    (b"\x01" * 33, "got 33 bytes"),
    (KEY + b"\n", "got 33 bytes"),  # a raw key is never whitespace-stripped
    (b"ab" * 31 + b"c\n", "got 63 hex characters"),  # a hex key one digit short is named as such
    (b"zz" * 32, "not hexadecimal"),
    (b"ab" * 16, "16 bytes"),  # 32 hex characters: a 128-bit key in hex, not 32 raw bytes
    (b"\x00" * 32, "all-zero"),
    (b"00" * 32, "all-zero"),
])
def test_bad_keys_are_refused_with_one_line(data: bytes, words: str) -> None:
    with pytest.raises(SigningError, match=words) as exc:
        key_from_bytes(data)
    assert "\n" not in str(exc.value)


def test_passphrase_is_sha256_of_utf8_as_mavproxy() -> None:
    assert key_from_passphrase("correct horse") == hashlib.sha256(b"correct horse").digest()
    assert key_from_passphrase("비밀") == hashlib.sha256("비밀".encode()).digest()
    with pytest.raises(SigningError):
        key_from_passphrase("")


@pytest.mark.parametrize("mode", [0o600, 0o400, stat.S_IFREG | 0o600, stat.S_IFREG | 0o700])
def test_key_file_private_modes_are_accepted(mode: int) -> None:
    assert load_key_file(mode, KEY.hex().encode()) == KEY


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o644, 0o666, 0o620, stat.S_IFREG | 0o660])
def test_key_file_open_modes_are_refused_like_ssh(mode: int) -> None:
    with pytest.raises(SigningError, match=r"k\.key: permissions 0\d{3} are too open"):
        load_key_file(mode, KEY, name="k.key")


def test_key_file_must_be_regular_and_its_errors_name_it() -> None:
    with pytest.raises(SigningError, match="not a regular file"):
        load_key_file(stat.S_IFDIR | 0o700, KEY)
    with pytest.raises(SigningError, match=r"^k\.key: key must be"):
        load_key_file(0o600, b"short", name="k.key")


# --- timestamps ---------------------------------------------------------------------------------------------------

def test_timestamp_epoch_and_units() -> None:
    assert SIGNING_EPOCH_UNIX_S == 1420070400  # 2015-01-01T00:00:00Z
    assert timestamp_from_unix(SIGNING_EPOCH_UNIX_S) == 0
    assert timestamp_from_unix(SIGNING_EPOCH_UNIX_S + 1.0) == 100_000
    assert timestamp_from_unix(SIGNING_EPOCH_UNIX_S + 0.00002) == 2
    assert timestamp_from_unix(0.0) == 0  # a clock before 2015 does not go negative
    # MAVProxy's `signing setup`: int((now - 1420070400) * 1e5)
    assert timestamp_from_unix(NOW) == int((NOW - 1420070400) * 1e5)


def test_signer_is_strictly_monotonic_even_when_the_clock_stalls_or_steps_back() -> None:
    s = Signer(KEY)
    stamps = [s.next_timestamp(t) for t in (NOW, NOW, NOW, NOW - 30.0, NOW + 1.0, NOW + 1.0)]
    assert stamps[:4] == [NOW_TS, NOW_TS + 1, NOW_TS + 2, NOW_TS + 3]
    assert stamps[4] == timestamp_from_unix(NOW + 1.0)
    assert stamps[5] == stamps[4] + 1
    assert Signer(KEY, initial_timestamp=NOW_TS + 500).next_timestamp(NOW) == NOW_TS + 501


# --- sign / verify against pymavlink ------------------------------------------------------------------------------

def test_pymavlink_signed_frames_verify() -> None:
    for link_id in (0, 7, 255):
        frame = pymavlink_signed(command_long(), link_id=link_id)
        assert verify(frame, KEY)
        assert not verify(frame, OTHER_KEY)
        info = frame_info(frame)
        assert (info.signed, info.link_id, info.timestamp, info.msg_id) == (True, link_id, NOW_TS, 76)


def test_our_signature_is_byte_identical_to_pymavlink_and_pymavlink_accepts_it() -> None:
    msg = command_long()
    ours = sign(unsigned(msg, seq=42), KEY, 3, NOW_TS + 9)
    assert ours == pymavlink_signed(msg, link_id=3, timestamp=NOW_TS + 9, seq=42)
    assert pymavlink_accepts(ours, KEY)
    assert not pymavlink_accepts(ours, OTHER_KEY)


def test_signed_frames_still_decode_through_our_codec() -> None:
    a, b = Codec(sysid=255, compid=190), Codec(sysid=1, compid=1)
    signer = Signer(KEY, link_id=1)
    frames = b.decode_datagram(b"".join(signer.sign(a.encode(command_long()), NOW) for _ in range(3)))
    assert [f.name for f in frames] == ["COMMAND_LONG"] * 3
    assert all(verify(f.raw, KEY) for f in frames)


def test_sign_refuses_what_is_not_one_unsigned_v2_frame() -> None:
    frame = unsigned(command_long())
    for bad in (frame[:-1], frame + b"\x00", sign(frame, KEY, 0, 1), b"\xfe" + frame[1:]):
        with pytest.raises(LocalProtocolError):
            sign(bad, KEY, 0, 1)
    with pytest.raises(LocalProtocolError):
        sign(frame, KEY, 256, 1)
    with pytest.raises(LocalProtocolError):
        sign(frame, KEY, 0, 1 << 48)


@given(payload=st.binary(min_size=1, max_size=100), link_id=st.integers(0, 255),
       timestamp=st.integers(0, (1 << 48) - 1), seq=st.integers(0, 255))
def test_round_trip_with_pymavlink_any_payload(payload: bytes, link_id: int, timestamp: int, seq: int) -> None:
    msg = mav.MAVLink_statustext_message(6, payload.ljust(50, b"\x00")[:50])
    ours = sign(unsigned(msg, seq=seq), KEY, link_id, timestamp)
    assert ours == pymavlink_signed(msg, link_id=link_id, timestamp=timestamp, seq=seq)
    assert verify(ours, KEY)
    flipped = bytearray(ours)
    flipped[len(ours) // 2] ^= 0x10
    assert not verify(bytes(flipped), KEY)


# --- the policy ---------------------------------------------------------------------------------------------------

def test_policy_accepts_pymavlink_signed_frames_and_counts_them() -> None:
    p = SigningPolicy(KEY)
    v = p.check(pymavlink_signed(command_long(), link_id=2), "udp", NOW)
    assert v.accepted and v.reason == "ok"
    assert (v.msg_id, v.sysid, v.compid, v.link_id, v.timestamp) == (76, 255, 190, 2, NOW_TS)
    assert p.counts["ok"] == 1 and p.counts_by_link["udp"]["ok"] == 1
    assert p.streams == {(2, 255, 190): NOW_TS}


@pytest.mark.parametrize("case, reason", [
    ("wrong_key", "bad_signature"),
    ("bit_flip_payload", "bad_signature"),
    ("bit_flip_signature", "bad_signature"),
    ("truncated", "bad_signature"),
    ("unsigned", "unsigned"),
    ("unsigned_v1_heartbeat", "unsigned"),
    ("future", "future"),
    ("stale_stream", "stale_stream"),
])
def test_each_rejection_has_its_reason_and_counter(case: str, reason: str) -> None:
    good = pymavlink_signed(command_long())
    frames = {
        "wrong_key": pymavlink_signed(command_long(), key=OTHER_KEY),
        "bit_flip_payload": good[:12] + bytes((good[12] ^ 1,)) + good[13:],
        "bit_flip_signature": good[:-1] + bytes((good[-1] ^ 0x80,)),
        "truncated": good[:-1],
        "unsigned": unsigned(command_long()),
        "unsigned_v1_heartbeat": bytes(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3).pack(
            mav.MAVLink(None, srcSystem=255, srcComponent=190), force_mavlink1=True)),
        "future": pymavlink_signed(command_long(), timestamp=NOW_TS + 61 * 100_000),
        "stale_stream": pymavlink_signed(command_long(), timestamp=NOW_TS - 61 * 100_000),
    }
    p = SigningPolicy(KEY)
    v = p.check(frames[case], "udp", NOW)
    assert v.reason == reason and not v.accepted
    assert p.counts[reason] == 1 and sum(p.counts.values()) == 1
    assert p.counts_by_link == {"udp": {**dict.fromkeys(p.counts, 0), reason: 1}}
    assert p.streams == {}


def test_within_the_window_is_accepted() -> None:
    p = SigningPolicy(KEY)
    assert p.check(pymavlink_signed(command_long(), sysid=250, timestamp=NOW_TS + 59 * 100_000), 0, NOW).accepted
    assert p.check(pymavlink_signed(command_long(), sysid=251, timestamp=NOW_TS - 59 * 100_000), 0, NOW).accepted


def test_replay_and_old_timestamps_on_a_known_stream_are_refused() -> None:
    p = SigningPolicy(KEY)
    first = pymavlink_signed(command_long(), timestamp=NOW_TS + 10)
    assert p.check(first, "udp", NOW).reason == "ok"
    assert p.check(first, "udp", NOW).reason == "replay"
    assert p.check(first, "tcp", NOW).reason == "replay"  # streams are shared by our links
    older = pymavlink_signed(command_long(), timestamp=NOW_TS + 5)
    assert p.check(older, "udp", NOW).reason == "replay"
    assert p.check(pymavlink_signed(command_long(), timestamp=NOW_TS + 11), "udp", NOW).reason == "ok"
    # another link_id, sysid or compid is another stream
    assert p.check(pymavlink_signed(command_long(), timestamp=NOW_TS + 5, link_id=1), "udp", NOW).reason == "ok"
    assert p.check(pymavlink_signed(command_long(), timestamp=NOW_TS + 5, compid=191), "udp", NOW).reason == "ok"
    assert p.counts["replay"] == 3 and p.counts["ok"] == 4
    assert p.counts_by_link["tcp"]["replay"] == 1


def test_a_bad_frame_never_advances_the_stream_timestamp() -> None:
    """pymavlink stores the timestamp before checking the signature; a forged far-ahead frame must not lock out the
    real sender."""
    p = SigningPolicy(KEY)
    assert p.check(pymavlink_signed(command_long(), timestamp=NOW_TS), "udp", NOW).reason == "ok"
    forged = pymavlink_signed(command_long(), key=OTHER_KEY, timestamp=NOW_TS + 50 * 100_000)
    assert p.check(forged, "udp", NOW).reason == "bad_signature"
    damaged = bytearray(pymavlink_signed(command_long(), timestamp=NOW_TS + 40 * 100_000))
    damaged[-3] ^= 0xFF
    assert p.check(bytes(damaged), "udp", NOW).reason == "bad_signature"
    assert p.streams == {(0, 255, 190): NOW_TS}
    assert p.check(pymavlink_signed(command_long(), timestamp=NOW_TS + 1), "udp", NOW).reason == "ok"


def test_pymavlink_itself_is_locked_out_by_a_forged_timestamp() -> None:
    """Why we do not copy pymavlink: the same forged frame makes pymavlink refuse the next genuine one."""
    rx = mav.MAVLink(None)
    rx.signing.secret_key = KEY
    rx.decode(bytearray(pymavlink_signed(command_long(), timestamp=NOW_TS)))
    with pytest.raises(mav.MAVError):
        rx.decode(bytearray(pymavlink_signed(command_long(), key=OTHER_KEY, timestamp=NOW_TS + 10**6)))
    with pytest.raises(mav.MAVError):
        rx.decode(bytearray(pymavlink_signed(command_long(), timestamp=NOW_TS + 1)))


def test_allow_list_is_radio_status_only_and_signed_ones_are_still_checked() -> None:
    p = SigningPolicy(KEY)
    radio = mav.MAVLink_radio_status_message(200, 180, 90, 10, 10, 0, 0)
    assert p.check(unsigned(radio, sysid=51, compid=68), "serial", NOW).reason == "unsigned_allowed"
    assert p.check(unsigned(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)), "serial", NOW).reason == "unsigned"
    assert p.check(pymavlink_signed(radio, key=OTHER_KEY), "serial", NOW).reason == "bad_signature"
    assert p.counts_by_link["serial"]["unsigned_allowed"] == 1
    strict = SigningPolicy(KEY, allow_unsigned=())
    assert strict.check(unsigned(radio), "serial", NOW).reason == "unsigned"


def test_policy_input_errors() -> None:
    p = SigningPolicy(KEY)
    with pytest.raises(LocalProtocolError):
        p.check(b"\x00garbage", "udp", NOW)
    with pytest.raises(SigningError):
        SigningPolicy(b"\x00" * 32)
    with pytest.raises(ValueError):
        SigningPolicy(KEY, window_s=0)
