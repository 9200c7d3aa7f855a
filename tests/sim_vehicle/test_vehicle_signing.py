"""The vehicle's signing policy, in memory (issue 15 items 2 and 6): what each refused frame gets, and what a trusted
SETUP_SIGNING does. A ground station is a ``Codec`` with a ``SigningSession`` of its own; the clocks are fake."""

from __future__ import annotations

import hashlib

import pytest

from link.codec import Codec, Frame
from link.dialect import MAVLinkMessage, mav
from link.profile import MAV_CMD_GUST
from link.signing import sign, timestamp_from_unix, verify
from link.signing_session import SigningSession
from sim_vehicle.vehicle.core import Vehicle, VehicleConfig

KEY = hashlib.sha256(b"correct horse").digest()
OTHER = hashlib.sha256(b"battery staple").digest()
T0 = 1_800_000_000.0  # Unix s (2027)


class Clock:
    def __init__(self) -> None:
        self.now = T0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock() -> Clock:
    return Clock()


def vehicle(clock: Clock, key: bytes | None = KEY, *, fixed: bool = True) -> Vehicle:
    return Vehicle(VehicleConfig(), signing=SigningSession(key, fixed=fixed and key is not None, clock=clock))


def gcs(clock: Clock, key: bytes | None = KEY, link_id: int = 7) -> Codec:
    return Codec(sysid=255, compid=190, signing=None if key is None else SigningSession(key, link_id=link_id,
                                                                                        clock=clock))


def listen(v: Vehicle, datagrams: list[bytes]) -> list[Frame]:
    """What a ground station without signing decodes of the vehicle's frames (it checks nothing)."""
    rx = Codec(sysid=255, compid=191)
    return [f for d in datagrams for f in rx.decode_datagram(d)]


def arm_msg(arm: float = 1.0) -> MAVLinkMessage:
    return mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, arm, 0, 0, 0, 0, 0, 0)


def acks(frames: list[Frame]) -> list[int]:
    return [f.msg.result for f in frames if f.name == "COMMAND_ACK"]


def texts(v: Vehicle, clock: Clock, wall_s: float, n: int = 3) -> list[str]:
    out: list[str] = []
    for i in range(n):
        out += [f.msg.text for f in listen(v, v.tick(wall_s + i * 0.01)) if f.name == "STATUSTEXT"]
    return out


def test_every_frame_the_vehicle_sends_is_signed_with_its_key(clock: Clock) -> None:
    v = vehicle(clock)
    sent = [d for _ in range(50) for d in v.tick(10.0)]
    frames = [f for d in sent for f in Codec(sysid=255, compid=190).decode_datagram(d)]
    assert len(frames) > 20
    assert all(verify(f.raw, KEY) for f in frames)
    ts = [int.from_bytes(f.raw[-12:-6], "little") for f in frames]
    assert ts == sorted(ts) and len(set(ts)) == len(ts)  # strictly increasing


def test_a_signed_arm_is_executed(clock: Clock) -> None:
    v, g = vehicle(clock), gcs(clock)
    assert acks(listen(v, v.receive(g.encode(arm_msg()), 10.0))) == [mav.MAV_RESULT_ACCEPTED]
    assert v.autopilot.armed
    assert v.signing.counts["ok"] == 1


@pytest.mark.parametrize("attack, reason", [
    ("unsigned", "unsigned"), ("other key", "bad_signature"), ("replay", "replay"),
    ("stale stream", "stale_stream"), ("future", "future"), ("flipped bit", "bad_signature"),
])
def test_a_refused_arm_does_nothing_and_is_counted_by_reason(clock: Clock, attack: str, reason: str) -> None:
    v = vehicle(clock)
    if attack == "unsigned":
        data = gcs(clock, None).encode(arm_msg())
    elif attack == "other key":
        data = gcs(clock, OTHER).encode(arm_msg())
    elif attack == "replay":
        data = gcs(clock).encode(arm_msg(0.0))  # a disarm, captured and replayed
        assert acks(listen(v, v.receive(data, 10.0))) == [mav.MAV_RESULT_ACCEPTED]
    elif attack == "flipped bit":
        raw = bytearray(gcs(clock).encode(arm_msg()))
        raw[-1] ^= 1  # the last signature byte
        data = bytes(raw)
    else:
        unsigned = gcs(clock, None).encode(arm_msg())
        offset_s = -61.0 if attack == "stale stream" else 61.0
        data = sign(unsigned, KEY, 3, timestamp_from_unix(T0 + offset_s))
    before = dict(v.signing.counts)
    replies = listen(v, v.receive(data, 11.0))
    assert replies == [] and not v.autopilot.armed
    assert v.signing.counts[reason] == before[reason] + 1
    assert v.codec.stats.rejected == 1
    report = texts(v, clock, 12.0)
    assert any(t.startswith(f"Signing: refused 1 {reason}") for t in report), report


def test_unsigned_param_set_mission_upload_and_gust_are_refused(clock: Clock) -> None:
    v, bad = vehicle(clock), gcs(clock, None)
    old = v.params.get("CTL_LAW")
    frames = [mav.MAVLink_param_set_message(1, 1, b"CTL_LAW", 1.0, mav.MAV_PARAM_TYPE_INT32),
              mav.MAVLink_mission_count_message(1, 1, 1, 0),
              mav.MAVLink_command_long_message(1, 1, MAV_CMD_GUST, 0, 5.0, 0, 0, 1.0, 0, 0, 0)]
    for m in frames:
        assert listen(v, v.receive(bad.encode(m), 10.0)) == []
    assert v.params.get("CTL_LAW") == old
    assert v.signing.counts["unsigned"] == 3
    assert not any(f.name in ("MISSION_REQUEST_INT", "COMMAND_ACK", "PARAM_VALUE") for f in listen(v, v.tick(10.0)))


def test_an_unsigned_heartbeat_does_not_count_as_a_ground_station(clock: Clock) -> None:
    v = vehicle(clock)
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    v.receive(gcs(clock, None).encode(hb), 10.0)
    assert v.gcs_heartbeat_wall_s is None
    v.receive(gcs(clock).encode(hb), 10.5)
    assert v.gcs_heartbeat_wall_s == 10.5


def test_rejection_reports_come_at_most_every_10_s_and_the_counters_are_readable(clock: Clock) -> None:
    v, bad = vehicle(clock), gcs(clock, None)
    seen: list[str] = []
    counters: dict[str, int] = {}
    for i in range(300):  # 30 s of wall time at 10 unsigned arms per second
        wall = 10.0 + i * 0.1
        v.receive(bad.encode(arm_msg()), wall)
        for f in listen(v, v.tick(wall)):
            if f.name == "STATUSTEXT" and f.msg.text.startswith("Signing"):
                seen.append(f.msg.text)
            elif f.name == "NAMED_VALUE_INT":
                counters[f.msg.name] = f.msg.value
    assert 3 <= len(seen) <= 4, seen
    assert seen[0].startswith("Signing: refused 1 unsigned (last 255/190 msg 76)")
    assert counters["SIGN_UNSIG"] >= 290 and counters["SIGN_BAD"] == 0 and counters["SIGN_OK"] == 0


def setup_msg(key: bytes, ts: int = 0) -> MAVLinkMessage:
    return mav.MAVLink_setup_signing_message(1, 1, list(key), ts)


def test_setup_signing_over_a_trusted_link_turns_signing_on_and_rotates_the_key(clock: Clock) -> None:
    v = vehicle(clock, None)
    plain = gcs(clock, None)
    assert acks(listen(v, v.receive(plain.encode(arm_msg(0.0)), 10.0))) == [mav.MAV_RESULT_ACCEPTED]
    v.receive(plain.encode(setup_msg(KEY, timestamp_from_unix(T0))), 10.1, trusted=True)
    assert v.signing.active and v.signing.key_id == hashlib.sha256(KEY).hexdigest()[:8]
    assert listen(v, v.receive(plain.encode(arm_msg(0.0)), 10.2)) == []  # unsigned: refused now
    assert acks(listen(v, v.receive(gcs(clock, KEY).encode(arm_msg(0.0)), 10.3))) == [mav.MAV_RESULT_ACCEPTED]
    # rotation: an unsigned SETUP_SIGNING on the trusted link is still taken (the physical-access path) ...
    v.receive(plain.encode(setup_msg(OTHER)), 10.4, trusted=True)
    assert v.signing.key_id == hashlib.sha256(OTHER).hexdigest()[:8]
    assert v.signing.counts["unsigned"] == 1 and v.signing.counts["unsigned_allowed"] == 1  # the arm; the setup
    clock.now += 1.0
    assert listen(v, v.receive(gcs(clock, KEY, link_id=8).encode(arm_msg(0.0)), 10.5)) == []  # the old key
    assert acks(listen(v, v.receive(gcs(clock, OTHER).encode(arm_msg(0.0)), 10.6))) == [mav.MAV_RESULT_ACCEPTED]
    # ... and a zero key turns signing off (the spec)
    v.receive(plain.encode(setup_msg(bytes(32))), 10.7, trusted=True)
    assert not v.signing.active
    assert acks(listen(v, v.receive(plain.encode(arm_msg(0.0)), 10.8))) == [mav.MAV_RESULT_ACCEPTED]


def test_setup_signing_from_an_untrusted_link_is_refused_signed_or_not(clock: Clock) -> None:
    v = vehicle(clock, None)
    replies = listen(v, v.receive(gcs(clock, None).encode(setup_msg(KEY)), 10.0, trusted=False))
    assert not v.signing.active
    assert [f.msg.text for f in replies if f.name == "STATUSTEXT"] == ["SETUP_SIGNING refused: not a trusted link"]
    v2 = vehicle(clock, KEY, fixed=False)
    v2.receive(gcs(clock, KEY).encode(setup_msg(OTHER)), 10.0, trusted=False)  # even signed with the key
    assert v2.signing.key_id == hashlib.sha256(KEY).hexdigest()[:8]


def test_a_key_from_the_command_line_refuses_setup_signing(clock: Clock) -> None:
    v = vehicle(clock, KEY, fixed=True)
    replies = listen(v, v.receive(gcs(clock, KEY).encode(setup_msg(OTHER)), 10.0, trusted=True))
    assert v.signing.key_id == hashlib.sha256(KEY).hexdigest()[:8]
    assert [f.msg.text for f in replies if f.name == "STATUSTEXT"] == ["SETUP_SIGNING refused: key fixed by "
                                                                        "--signing-key"]


def test_setup_signing_for_another_system_is_ignored(clock: Clock) -> None:
    v = vehicle(clock, None)
    v.receive(gcs(clock, None).encode(mav.MAVLink_setup_signing_message(2, 1, list(KEY), 0)), 10.0, trusted=True)
    assert not v.signing.active
