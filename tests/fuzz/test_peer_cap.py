"""PeerTracker keeps at most MAX_PEERS peers: spoofed (sysid, compid) pairs cannot grow memory, and the real
vehicle (many frames) is never the one forgotten."""

from __future__ import annotations

import random

from link.codec import Codec
from link.dialect import mav
from link.heartbeat import MAX_PEERS, PeerTracker, heartbeat_message

HB = heartbeat_message(mav_type=mav.MAV_TYPE_QUADROTOR, autopilot=mav.MAV_AUTOPILOT_PX4, base_mode=0,
                       custom_mode=0, system_status=mav.MAV_STATE_STANDBY)


def test_spoofed_sources_stay_within_the_cap_and_the_vehicle_stays_tracked() -> None:
    tracker = PeerTracker(own_sysid=255, own_compid=190)
    vehicle = Codec(sysid=1, compid=1)
    rx = Codec(sysid=255, compid=190)
    rng = random.Random(0)
    t = 0.0
    for k in range(20_000):
        t += 0.001
        if k % 20 == 0:  # the vehicle: 50 frames a second, none lost
            for f in rx.decode(vehicle.encode(HB)):
                tracker.handle(f, t)
        spoof = Codec(sysid=rng.randint(2, 255), compid=rng.randint(0, 255))  # the vehicle's own: below
        for f in rx.decode(spoof.encode(HB)):
            tracker.handle(f, t)
        assert len(tracker.peers) <= MAX_PEERS
    v = tracker.peers[(1, 1)]
    assert v.received == 1000 and v.lost == 0 and v.mav_type == mav.MAV_TYPE_QUADROTOR
    assert tracker.evicted > 10_000


def test_an_established_peer_is_kept_over_a_newcomer() -> None:
    tracker = PeerTracker(own_sysid=255, own_compid=190, max_peers=3)
    rx = Codec(sysid=255, compid=190)
    for sysid, n in ((1, 5), (2, 3), (3, 1)):
        c = Codec(sysid=sysid, compid=1)
        for i in range(n):
            for f in rx.decode(c.encode(HB)):
                tracker.handle(f, float(i))
    for f in rx.decode(Codec(sysid=4, compid=1).encode(HB)):
        tracker.handle(f, 10.0)
    assert set(tracker.peers) == {(1, 1), (2, 1), (4, 1)} and tracker.evicted == 1
