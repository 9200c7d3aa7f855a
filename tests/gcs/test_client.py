"""gcs.client against a real ``sim-vehicle`` process on loopback (and a tiny fake autopilot).

Every await is bounded with ``asyncio.wait_for``; each test runs its own event loop with ``asyncio.run``.
The vehicle runs at --speed 4 (tests.interop.conftest), so flight phases take a quarter of their
simulated time.
"""

from __future__ import annotations

import asyncio
import math
import socket
import time
from collections.abc import Awaitable, Callable
from typing import TypeVar

import numpy as np
import pytest

from gcs.client import (
    CommandDenied,
    CommandUnsupported,
    ConnectTimeout,
    MissionItem,
    ParamError,
    State,
    Vehicle,
)
from gcs.client.modes import px4_custom_mode, px4_mode_from_name, px4_mode_name
from gcs.client.state import wind_from_ned
from link.codec import Codec
from link.dialect import mav
from link.heartbeat import heartbeat_message
from tests.interop.conftest import VehicleProc, free_port, vehicle_process  # noqa: F401  (fixture)

T = TypeVar("T")
STEP_S = 5.0  # bound on any single command or wait


def bounded(aw: Awaitable[T], timeout_s: float = STEP_S) -> Awaitable[T]:
    return asyncio.wait_for(aw, timeout_s)


async def wait_state(v: Vehicle, pred: Callable[[State], bool], timeout_s: float, what: str) -> State:
    """Poll the snapshot until ``pred`` holds; fail with the last state after ``timeout_s`` (wall)."""
    deadline = time.monotonic() + timeout_s
    while True:
        s = v.state
        try:
            if pred(s):
                return s
        except TypeError:  # a field still None
            pass
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}; last state: {s}")
        await asyncio.sleep(0.05)


def dist(a: tuple[float, float, float] | None, b: tuple[float, float, float]) -> float:
    assert a is not None
    return float(np.linalg.norm(np.subtract(a, b)))


# ------------------------------------------------------------------------------------------ pure

def test_px4_mode_names_round_trip() -> None:
    assert px4_mode_name(px4_custom_mode(4, 3)) == "AUTO.LOITER"
    assert px4_mode_name(0x03040000) == "AUTO.LOITER"
    assert px4_mode_name(px4_custom_mode(6)) == "OFFBOARD"
    assert px4_mode_name(px4_custom_mode(42, 1)) == "MODE(42,1)"
    for name in ("AUTO.TAKEOFF", "AUTO.MISSION", "AUTO.RTL", "AUTO.LAND", "POSCTL", "OFFBOARD"):
        assert px4_mode_name(px4_custom_mode(*px4_mode_from_name(name))) == name
    # every mode of PX4 v1.18's px4_custom_mode.h, by its numbers
    px4 = {(1, 0): "MANUAL", (2, 0): "ALTCTL", (3, 0): "POSCTL", (3, 1): "POSCTL.ORBIT", (3, 2): "POSCTL.SLOW",
           (5, 0): "ACRO", (6, 0): "OFFBOARD", (7, 0): "STABILIZED", (8, 0): "RATTITUDE", (10, 0): "TERMINATION",
           (11, 0): "ALTITUDE_CRUISE", (4, 1): "AUTO.READY", (4, 2): "AUTO.TAKEOFF", (4, 3): "AUTO.LOITER",
           (4, 4): "AUTO.MISSION", (4, 5): "AUTO.RTL", (4, 6): "AUTO.LAND", (4, 8): "AUTO.FOLLOW_TARGET",
           (4, 9): "AUTO.PRECLAND", (4, 10): "AUTO.VTOL_TAKEOFF", (4, 11): "AUTO.EXTERNAL1", (4, 18): "AUTO.EXTERNAL8"}
    for (main, sub), name in px4.items():
        assert px4_mode_name(px4_custom_mode(main, sub)) == name
        assert px4_mode_from_name(name) == (main, sub)
    assert px4_mode_name(px4_custom_mode(3, 7)) == "POSCTL"  # an unnamed POSCTL sub mode is still POSCTL
    with pytest.raises(ValueError, match="sub mode"):
        px4_mode_from_name("POSCTL.DANCE")


@pytest.mark.parametrize(("x", "y", "from_deg"), [(1.0, 1.0, 225.0), (-2.0, 0.0, 0.0), (0.0, -3.0, 90.0),
                                                  (0.0, 3.0, 270.0)])
def test_wind_from_direction(x: float, y: float, from_deg: float) -> None:
    w = wind_from_ned(x, y, 0.0)
    assert w.speed_m_s == pytest.approx(math.hypot(x, y))
    assert w.from_deg == pytest.approx(from_deg)


# ----------------------------------------------------------------------------- fake autopilot

@pytest.mark.timeout(30)
def test_connect_times_out_without_autopilot() -> None:
    async def main() -> None:
        t0 = time.monotonic()
        with pytest.raises(ConnectTimeout):
            await bounded(Vehicle.connect(f"udpin://127.0.0.1:{free_port()}", timeout_s=0.5))
        assert time.monotonic() - t0 < 2.0

    asyncio.run(main())


@pytest.mark.timeout(30)
def test_gust_without_wind_cov_is_unsupported_and_not_sent() -> None:
    """A PX4-like autopilot that streams no WIND_COV: gust() raises before sending anything."""

    async def main() -> None:
        port = free_port()
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.setblocking(False)
        codec = Codec(sysid=1, compid=1)
        hb = heartbeat_message(mav_type=mav.MAV_TYPE_QUADROTOR, autopilot=mav.MAV_AUTOPILOT_PX4,
                               base_mode=mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                               custom_mode=px4_custom_mode(4, 3), system_status=mav.MAV_STATE_STANDBY)

        async def beat() -> None:
            while True:
                sock.sendto(codec.encode(hb), ("127.0.0.1", port))
                await asyncio.sleep(0.2)

        beater = asyncio.create_task(beat())
        try:
            async with await bounded(Vehicle.connect(f"udpin://127.0.0.1:{port}", timeout_s=3)) as v:
                await wait_state(v, lambda s: s.mode == "AUTO.LOITER", 2.0, "fake mode")
                with pytest.raises(CommandUnsupported):
                    await bounded(v.gust(3, 5, 225))
                await asyncio.sleep(0.4)
                rx = Codec(sysid=1, compid=1)
                names: list[str] = []
                while True:
                    try:
                        data = sock.recv(4096)
                    except BlockingIOError:
                        break
                    names += [f.name for f in rx.decode_datagram(data)]
                assert "HEARTBEAT" in names  # our GCS heartbeat reached the fake autopilot
                assert not {"COMMAND_LONG", "COMMAND_INT"} & set(names)
        finally:
            beater.cancel()
            sock.close()

    asyncio.run(main())


# ------------------------------------------------------------------------------- real vehicle

@pytest.mark.timeout(90)
def test_flight_against_sim_vehicle(vehicle_process: Callable[..., VehicleProc]) -> None:  # noqa: F811
    vp = vehicle_process()

    async def main() -> None:
        async with await bounded(Vehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=10), 12) as v:
            s = await wait_state(v, lambda s: s.home is not None and s.mode == "AUTO.LOITER"
                                 and s.landed_state == "ON_GROUND", 6.0, "home and AUTO.LOITER")
            assert s.home is not None
            assert (s.home.lat_deg, s.home.lon_deg, s.home.alt_m) == pytest.approx((37.2939, 126.9754, 60.0),
                                                                                    abs=1e-6)
            assert not s.armed
            assert s.law == 2  # ASTRL by default, from CTL[37]

            # parameters
            assert await bounded(v.get_param("MIS_TAKEOFF_ALT")) == pytest.approx(2.5)
            await bounded(v.set_param("MIS_TAKEOFF_ALT", 3.25))
            assert await bounded(v.get_param("MIS_TAKEOFF_ALT")) == pytest.approx(3.25)
            await bounded(v.set_param("MIS_TAKEOFF_ALT", 2.5))
            with pytest.raises(ParamError):
                await bounded(v.get_param("NO_SUCH_PARAM"))
            with pytest.raises(ParamError):
                await bounded(v.set_param("NO_SUCH_PARAM", 1.0))
            assert await bounded(v.get_param("SYS_AUTOSTART")) == 4001  # INT32, bytewise

            # mission round trip on the ground
            home = s.home
            items = [MissionItem(seq=i, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                 command=mav.MAV_CMD_NAV_WAYPOINT, current=int(i == 0), autocontinue=1,
                                 param1=0.0, param2=0.3, param3=0.0, param4=math.nan,
                                 x=round(home.lat_deg * 1e7) + 10 * i, y=round(home.lon_deg * 1e7), z=2.0)
                     for i in range(3)]
            await bounded(v.upload_mission(items), 12)
            got = await bounded(v.download_mission(), 12)
            assert [(g.seq, g.command, g.x, g.y, g.z) for g in got] == [(i.seq, i.command, i.x, i.y, i.z)
                                                                        for i in items]
            await bounded(v.clear_mission(), 12)
            assert await bounded(v.download_mission(), 12) == []

            # arm, take off to 2 m
            await bounded(v.arm())
            await wait_state(v, lambda s: s.armed, 3.0, "armed")
            assert v.link.rtt_s is not None and 0 < v.link.rtt_s < 1.0
            await bounded(v.takeoff(2.0))
            await wait_state(v, lambda s: s.mode == "AUTO.LOITER" and s.landed_state == "IN_AIR"
                             and abs(s.position_enu[2] - 2.0) < 0.2, 15.0, "takeoff to 2 m")
            with pytest.raises(CommandDenied):
                await bounded(v.takeoff())  # already flying

            # goto (1, 1, 2) ENU
            await bounded(v.goto(1.0, 1.0, 2.0))
            await wait_state(v, lambda s: dist(s.position_enu, (1, 1, 2)) < 0.3
                             and dist(s.velocity_ned, (0, 0, 0)) < 0.3, 15.0, "goto (1, 1, 2)")

            # gust from 225 deg: blows toward +N, +E
            await bounded(v.gust(3.0, 5.0, 225.0))
            w = (await wait_state(v, lambda s: s.wind.speed_m_s > 0.5, 3.0, "gust")).wind
            for _ in range(5):
                assert w is not None
                assert 3.0 - 1e-3 <= w.speed_m_s <= 5.0 + 1e-3
                assert w.ned[0] > 0 and w.ned[1] > 0
                assert w.from_deg == pytest.approx(225.0, abs=1.0)
                await asyncio.sleep(0.1)
                w = v.state.wind
            await bounded(v.clear_gust())
            await wait_state(v, lambda s: s.wind.speed_m_s == 0.0, 3.0, "calm")
            await wait_state(v, lambda s: dist(s.position_enu, (1, 1, 2)) < 0.3, 15.0, "back at (1, 1, 2)")

            # switch the law in flight
            await bounded(v.set_law("tsta"))
            assert await bounded(v.get_param("CTL_LAW")) == 1
            await wait_state(v, lambda s: s.ctl is not None and s.ctl[37] == 1.0, 3.0, "CTL law 1")
            for _ in range(10):  # ~2.5 s of vehicle time hovering under TSTA
                assert dist(v.state.position_enu, (1, 1, 2)) < 0.3
                await asyncio.sleep(0.1)

            # telemetry stream: rate-limited snapshots
            t0 = time.monotonic()
            n = 0
            async def take() -> None:
                nonlocal n
                async for snap in v.telemetry(rate_hz=5):
                    assert snap.position_enu is not None
                    n += 1
                    if n == 4:
                        return
            await bounded(take())
            assert time.monotonic() - t0 >= 0.5  # 4 snapshots at ≤ 5 Hz need ≥ 0.6 s (3 periods)
            async def one_wind() -> object:
                async for m in v.messages("WIND_COV"):
                    return m
                return None
            assert (await bounded(one_wind())).get_type() == "WIND_COV"  # type: ignore[union-attr]

            # link health
            h = v.link
            assert not h.lost and h.since_heartbeat_s is not None and h.since_heartbeat_s < 1.0
            assert h.loss_fraction < 0.01 and h.bytes_per_s > 1000
            assert h.message_rates_hz["LOCAL_POSITION_NED"] > 50  # 50 Hz of vehicle time at speed 4

            # land: auto-disarm on the ground
            await bounded(v.land())
            s = await wait_state(v, lambda s: s.landed_state == "ON_GROUND" and not s.armed, 20.0,
                                 "landed and disarmed")
            assert s.position_enu is not None and s.position_enu[2] < 0.1
            texts = [t.text for t in s.statustext]
            assert "Armed" in texts and "Disarmed" in texts

    asyncio.run(main())


@pytest.mark.timeout(90)
def test_link_lost_and_regained(vehicle_process: Callable[..., VehicleProc]) -> None:  # noqa: F811
    vp = vehicle_process()

    async def main() -> None:
        async with await bounded(Vehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=10), 12) as v:
            await wait_state(v, lambda s: s.mode == "AUTO.LOITER", 5.0, "first heartbeat")
            assert not v.link.lost
            await asyncio.to_thread(vp.stop)
            t0 = time.monotonic()
            while not v.link.lost:
                assert time.monotonic() - t0 < 4.5, f"link not flagged lost: {v.link}"
                await asyncio.sleep(0.05)
            assert v.link.since_heartbeat_s is not None and v.link.since_heartbeat_s >= 3.5
            # the vehicle comes back on the same port: heartbeats clear the flag
            vehicle_process(port=vp.port)
            t0 = time.monotonic()
            while v.link.lost:
                assert time.monotonic() - t0 < 10.0, "link not regained"
                await asyncio.sleep(0.05)
            assert v.link.since_heartbeat_s is not None and v.link.since_heartbeat_s < 1.0

            # close() ends the streams
            async def count_heartbeats() -> int:
                n = 0
                async for _ in v.messages("HEARTBEAT"):
                    n += 1
                return n
            async def count_snapshots() -> int:
                n = 0
                async for _ in v.telemetry(rate_hz=20):
                    n += 1
                return n
            streams = [asyncio.create_task(count_heartbeats()), asyncio.create_task(count_snapshots())]
            await asyncio.sleep(0.6)
            await bounded(v.close())
            hb, snaps = await bounded(asyncio.gather(*streams))
            assert hb >= 1 and snaps >= 2

    asyncio.run(main())
