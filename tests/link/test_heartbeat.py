"""PeerTracker statistics, HEARTBEAT building and PX4 custom modes.

Frames are real: each test encodes messages with a Codec (so sequence numbers run 0, 1, ..., 255, 0,
...) and feeds the tracker the decoded frames it chooses to "receive".
"""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from link.codec import Codec, Frame
from link.dialect import MAVLinkMessage, mav
from link.errors import LocalProtocolError
from link.heartbeat import (
    PeerAppeared,
    PeerTracker,
    heartbeat_message,
    px4_custom_mode,
    px4_mode_from_custom,
)

QUAD_HB = heartbeat_message(mav_type=mav.MAV_TYPE_QUADROTOR, autopilot=mav.MAV_AUTOPILOT_PX4,
                            base_mode=mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode=0,
                            system_status=mav.MAV_STATE_STANDBY)
GCS_HB = heartbeat_message(mav_type=mav.MAV_TYPE_GCS, autopilot=mav.MAV_AUTOPILOT_INVALID, base_mode=0,
                           custom_mode=0, system_status=mav.MAV_STATE_ACTIVE)


def stream(n: int, *, sysid: int = 2, compid: int = 1, msg: MAVLinkMessage = QUAD_HB) -> list[Frame]:
    """``n`` consecutive frames from one sender; frame i has seq i % 256."""
    codec = Codec(sysid=sysid, compid=compid)
    frames = [f for _ in range(n) for f in codec.decode(codec.encode(msg))]
    assert [f.seq for f in frames] == [i % 256 for i in range(n)]
    return frames


def feed(tracker: PeerTracker, frames: list[Frame], now_s: float = 0.0) -> None:
    for f in frames:
        tracker.handle(f, now_s)


def tracker() -> PeerTracker:
    return PeerTracker(own_sysid=1, own_compid=1)


# --- sequence gaps ------------------------------------------------------------------------------


def test_loss_counted_from_sequence_gaps() -> None:
    t = tracker()
    frames = stream(10)
    feed(t, [f for f in frames if f.seq not in (3, 4, 7)])
    peer = t.peers[(2, 1)]
    assert (peer.received, peer.lost, peer.last_seq) == (7, 3, 9)
    assert peer.loss_fraction == pytest.approx(0.3)


def test_loss_counted_across_the_255_to_0_wrap() -> None:
    t = tracker()
    frames = stream(260)  # seqs 0..255 then 0..3
    # Receive 250..255 without 254, then 0, 2, 3 (seq 1 after the wrap is lost).
    feed(t, [frames[i] for i in (250, 251, 252, 253, 255, 256, 258, 259)])
    peer = t.peers[(2, 1)]
    assert (peer.received, peer.lost, peer.last_seq) == (8, 2, 3)
    assert peer.loss_fraction == pytest.approx(0.2)


def test_clean_wrap_is_no_loss() -> None:
    t = tracker()
    feed(t, stream(600))
    peer = t.peers[(2, 1)]
    assert (peer.received, peer.lost, peer.last_seq) == (600, 0, 599 % 256)
    assert peer.loss_fraction == 0.0


def test_restart_is_not_loss() -> None:
    t = tracker()
    feed(t, stream(100))  # seq 0..99
    feed(t, stream(10))  # the peer restarted: seq 0..9 again
    peer = t.peers[(2, 1)]
    assert (peer.received, peer.lost, peer.last_seq) == (110, 0, 9)


def test_restart_then_loss_counts_only_the_real_loss() -> None:
    t = tracker()
    feed(t, stream(100))
    restarted = stream(10)
    feed(t, [f for f in restarted if f.seq != 5])
    peer = t.peers[(2, 1)]
    assert (peer.received, peer.lost, peer.last_seq) == (109, 1, 9)


def test_reordered_frame_takes_its_loss_back() -> None:
    t = tracker()
    f = stream(9)
    feed(t, [f[5], f[7]])
    assert t.peers[(2, 1)].lost == 1
    feed(t, [f[6], f[8]])
    peer = t.peers[(2, 1)]
    assert (peer.received, peer.lost, peer.last_seq) == (4, 0, 8)


def test_duplicate_over_a_second_link_is_not_loss() -> None:
    t = tracker()
    f = stream(14)
    feed(t, [f[10], f[11], f[12], f[11], f[12], f[13]])  # 11 arrives again after 12: not a restart
    peer = t.peers[(2, 1)]
    assert (peer.received, peer.lost, peer.last_seq) == (6, 0, 13)


def test_stray_old_frame_does_not_move_the_sequence_back() -> None:
    t = tracker()
    f = stream(14)
    feed(t, [f[10], f[11], f[12], f[11], f[13]])
    peer = t.peers[(2, 1)]
    assert (peer.received, peer.lost, peer.last_seq) == (5, 0, 13)


@given(st.lists(st.integers(min_value=1, max_value=128), min_size=1, max_size=40))
def test_in_order_loss_equals_the_numbers_skipped(steps: list[int]) -> None:
    seqs = [0]
    for s in steps:
        seqs.append(seqs[-1] + s)
    frames = stream(seqs[-1] + 1)
    t = tracker()
    feed(t, [frames[i] for i in seqs])
    peer = t.peers[(2, 1)]
    assert peer.received == len(seqs)
    assert peer.lost == seqs[-1] + 1 - len(seqs)
    assert peer.last_seq == seqs[-1] % 256


# --- rate, heartbeats, identity -----------------------------------------------------------------


def test_rate_over_a_two_second_window() -> None:
    t = tracker()
    fast = stream(30, sysid=2)
    slow = stream(3, sysid=3)
    for k, f in enumerate(fast):  # 10 Hz from t = 0.0 to 2.9 s
        t.handle(f, k / 10)
    for k, f in enumerate(slow):  # 1 Hz at 0, 1, 2 s
        t.handle(f, float(k))
    # Window (0.95, 2.95]: 20 fast frames (1.0 .. 2.9 s), 2 slow ones (1 s, 2 s).
    assert t.peers[(2, 1)].rate_hz(2.95) == pytest.approx(10.0)
    assert t.peers[(3, 1)].rate_hz(2.95) == pytest.approx(1.0)
    assert t.peers[(2, 1)].rate_hz(4.0) == pytest.approx(4.5)  # window (2.0, 4.0]: 2.1 .. 2.9 s, 9 frames
    assert t.peers[(2, 1)].rate_hz(10.0) == 0.0


def test_gcs_last_heartbeat_time() -> None:
    t = tracker()
    gcs = stream(3, sysid=255, compid=190, msg=GCS_HB)
    assert t.gcs_last_heartbeat_s() is None
    t.handle(stream(1, sysid=2)[0], 0.5)  # a vehicle's heartbeat does not count
    assert t.gcs_last_heartbeat_s() is None
    t.handle(gcs[0], 1.0)
    t.handle(gcs[1], 2.0)
    t.handle(stream(2, sysid=2)[1], 2.5)
    assert t.gcs_last_heartbeat_s() == 2.0
    # A non-HEARTBEAT frame from the GCS is seen but is not a heartbeat.
    ping = mav.MAVLink_system_time_message(0, 0)
    t.handle(stream(3, sysid=255, compid=190, msg=ping)[2], 3.0)
    gcs_peer = t.peers[(255, 190)]
    assert (gcs_peer.mav_type, gcs_peer.autopilot) == (mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID)
    assert (gcs_peer.last_heartbeat_s, gcs_peer.last_seen_s, gcs_peer.first_seen_s) == (2.0, 3.0, 1.0)
    assert t.gcs_last_heartbeat_s() == 2.0
    assert (t.peers[(2, 1)].mav_type, t.peers[(2, 1)].autopilot) == (2, 12)


def test_own_echoes_are_ignored() -> None:
    t = tracker()
    out = t.handle(stream(1, sysid=1, compid=1)[0], 0.0)
    assert (out.messages, out.events) == ([], [])
    assert t.peers == {}
    # Another component of our own system is a peer.
    out = t.handle(stream(1, sysid=1, compid=154)[0], 0.0)
    assert out.events == [PeerAppeared(sysid=1, compid=154)]
    assert list(t.peers) == [(1, 154)]


def test_peer_appeared_only_on_the_first_frame() -> None:
    t = tracker()
    frames = stream(3, sysid=255, compid=190, msg=GCS_HB)
    assert t.handle(frames[0], 0.0).events == [PeerAppeared(sysid=255, compid=190)]
    assert t.handle(frames[1], 1.0).events == []
    out = t.handle(frames[2], 2.0)
    assert (out.messages, out.events) == ([], [])


def test_alive_and_address() -> None:
    t = tracker()
    t.handle(stream(1, sysid=2)[0], 0.0, address=("127.0.0.1", 14550))
    t.handle(stream(1, sysid=3)[0], 2.0, address=("127.0.0.1", 14551))
    assert [(p.sysid, p.address) for p in t.alive(3.0)] == [(2, ("127.0.0.1", 14550)),
                                                            (3, ("127.0.0.1", 14551))]
    assert [p.sysid for p in t.alive(3.5)] == [3]
    assert [p.sysid for p in t.alive(3.5, timeout_s=4.0)] == [2, 3]
    assert t.alive(6.0) == []
    # A frame without an address keeps the last known one.
    t.handle(stream(2, sysid=3)[1], 6.0)
    assert t.peers[(3, 1)].address == ("127.0.0.1", 14551)


# --- HEARTBEAT and PX4 modes --------------------------------------------------------------------


def test_heartbeat_message_round_trip() -> None:
    loiter = px4_custom_mode(4, 3)
    msg = heartbeat_message(mav_type=2, autopilot=12, base_mode=1 | 128, custom_mode=loiter, system_status=4)
    codec = Codec(sysid=1, compid=1)
    (f,) = codec.decode(codec.encode(msg))
    assert f.name == "HEARTBEAT"
    assert (f.msg.type, f.msg.autopilot, f.msg.base_mode, f.msg.custom_mode, f.msg.system_status,
            f.msg.mavlink_version) == (2, 12, 129, 50593792, 4, 3)


def test_px4_custom_mode_known_values() -> None:
    assert px4_custom_mode(4, 3) == 0x03040000 == 50593792  # AUTO.LOITER
    assert px4_custom_mode(4, 4) == 0x04040000  # AUTO.MISSION
    assert px4_custom_mode(6) == 0x00060000  # OFFBOARD
    assert px4_mode_from_custom(50593792) == (4, 3)
    assert px4_mode_from_custom(0x00030000) == (3, 0)  # POSCTL


@given(st.integers(0, 255), st.integers(0, 255))
def test_px4_custom_mode_round_trip(main: int, sub: int) -> None:
    assert px4_mode_from_custom(px4_custom_mode(main, sub)) == (main, sub)
    assert 0 <= px4_custom_mode(main, sub) < 2**32


@pytest.mark.parametrize("modes", [(256, 0), (-1, 0), (4, 256)])
def test_px4_custom_mode_rejects_out_of_range(modes: tuple[int, int]) -> None:
    with pytest.raises(LocalProtocolError):
        px4_custom_mode(*modes)
