"""The client's LinkHealth (issue 11, part 3): the LOST rule on a fake clock, and the public link counters of a
real client against a real ``sim-vehicle`` through a proxy that drops a fixed burst of datagrams."""

from __future__ import annotations

import asyncio
import socket
import time
from collections.abc import Callable

import pytest

from gcs.client import Vehicle
from gcs.client.health import LOST_AFTER_S, HealthMonitor
from link.codec import Codec
from link.dialect import mav
from tests.gcs.lossy_proxy import DropProxy
from tests.interop.conftest import VehicleProc, vehicle_process  # noqa: F401  (fixture)


def test_lost_only_after_3_5_s_without_heartbeat() -> None:
    h = HealthMonitor()
    assert not h.snapshot([], 100.0).lost and not h.check(100.0)  # never before the first heartbeat
    h.on_heartbeat(10.0)
    assert not h.snapshot([], 10.0 + LOST_AFTER_S).lost and not h.check(10.0 + LOST_AFTER_S)
    snap = h.snapshot([], 10.0 + LOST_AFTER_S + 0.01)
    assert snap.lost and snap.since_heartbeat_s == pytest.approx(3.51)
    assert h.check(13.51) and not h.check(13.6)  # the transition is reported once
    assert h.on_heartbeat(14.0) and not h.snapshot([], 14.1).lost


def test_snapshot_is_lost_even_when_check_was_not_called() -> None:
    """A starved timer task does not leave a stale 'not lost'."""
    h = HealthMonitor()
    h.on_heartbeat(0.0)
    assert h.snapshot([], 20.0).lost


def test_on_frame_counts_a_burst_longer_than_the_sequence() -> None:
    vehicle, gcs = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    h = HealthMonitor()
    for k in range(3000):
        raw = vehicle.encode(mav.MAVLink_attitude_message(k * 4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))  # 250 Hz
        if 1000 <= k < 1700:
            continue
        for fr in gcs.decode(raw):
            h.on_frame(fr, 50.0 + k * 0.004)
    s = h.snapshot([], 62.0, gcs.stats)
    assert (s.received_frames, s.lost_frames, s.bursts, s.longest_burst) == (2300, 700, 1, 700)
    assert s.longest_silence_s == pytest.approx(701 * 0.004, abs=1e-6)
    assert s.frames_in == 2300 and s.bad_frames == 0 and s.bytes_in > 0


# ------------------------------------------------------------------ a real client through a lossy proxy

def test_client_link_counters_through_a_dropping_proxy(vehicle_process: Callable[..., VehicleProc]) -> None:  # noqa: F811
    """A burst of 1,500 datagrams (several 8-bit wraps) lost between vehicle and client: the client's
    ``link`` counts exactly the frames the proxy dropped (plus any the kernel lost, which the proxy's
    count of forwarded frames and the proxy's own sequence check expose), in one burst."""
    client_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client_sock.bind(("127.0.0.1", 0))
    client_port = client_sock.getsockname()[1]
    client_sock.close()
    proxy = DropProxy(client_port, drop=lambda k: 1500 <= k < 3000)
    vp = vehicle_process(port=proxy.port)

    async def main() -> None:
        v = await asyncio.wait_for(Vehicle.connect(f"udpin://127.0.0.1:{client_port}", timeout_s=15), 20)
        try:
            deadline = time.monotonic() + 90
            while proxy.datagrams < 5000:
                assert time.monotonic() < deadline, f"vehicle too slow: {proxy.datagrams} datagrams"
                await asyncio.sleep(0.1)
            # garbage and a frame with a bad CRC, straight at the client
            junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            junk.sendto(b"\x00\x01garbage\xfd\x03", ("127.0.0.1", client_port))
            bad = bytearray(Codec(sysid=7, compid=1).encode(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3)))
            bad[-3] ^= 0xFF  # a flipped CRC byte
            junk.sendto(bytes(bad), ("127.0.0.1", client_port))
            junk.close()
            proxy.paused = True  # quiesce: everything forwarded has arrived or was lost in the kernel
            await asyncio.sleep(1.0)
            s = v.link
            received = s.received_frames
            kernel_lost = proxy.forwarded - received
            assert kernel_lost >= 0
            assert s.lost_frames == proxy.dropped + proxy.upstream_lost + kernel_lost, (s, proxy.dropped)
            assert proxy.dropped >= 1500 and s.longest_burst >= proxy.dropped
            assert s.bursts >= 1 and s.longest_silence_s > 0
            assert s.frames_in >= received and s.bytes_in > 0 and s.bad_frames >= 2
            print(f"proxy dropped {proxy.dropped} frames in 1500 datagrams; client: "
                  f"{s.received_frames} received, {s.lost_frames} lost, {s.bursts} burst(s), longest "
                  f"{s.longest_burst}, kernel lost {kernel_lost}, upstream {proxy.upstream_lost}")
        finally:
            await asyncio.wait_for(v.close(), 10)

    try:
        asyncio.run(main())
    finally:
        proxy.close()
        vp.stop()
