"""MAVSDK-Python (the gRPC API, `mavsdk-grpc` with its bundled mavsdk_server) flies the real vehicle.

The 14 steps of docs/clients.md: connect; health all OK; telemetry samples; arm; take off to
MIS_TAKEOFF_ALT; upload 3 waypoints with speeds, download and compare; run the mission to the end;
get / set / restore a float param; land; disarmed. Every step is bounded by a timeout.
"""

from __future__ import annotations

import asyncio
import math
import socket
from typing import Any

import pytest

from tests.interop.aio import first
from tests.interop.conftest import free_port

mavsdk_grpc = pytest.importorskip("mavsdk_grpc")
from mavsdk_grpc import System  # noqa: E402
from mavsdk_grpc.mission import MissionItem, MissionPlan  # noqa: E402


def waypoint(lat: float, lon: float, rel_alt: float, speed: float) -> MissionItem:
    nan = float("nan")
    return MissionItem(lat, lon, rel_alt, speed, True, nan, nan, MissionItem.CameraAction.NONE, nan, nan, 1.0, nan,
                       nan, MissionItem.VehicleAction.NONE)


async def fly(port: int, grpc_port: int) -> dict[str, Any]:
    seen: dict[str, Any] = {}
    drone = System(port=grpc_port)
    await asyncio.wait_for(drone.connect(system_address=f"udpin://127.0.0.1:{port}"), 20)
    await first(drone.core.connection_state(), lambda s: s.is_connected, 20)
    health = await first(drone.telemetry.health(),
                         lambda h: h.is_global_position_ok and h.is_local_position_ok and h.is_home_position_ok
                         and h.is_armable, 20)
    seen["health_all_ok"] = await first(drone.telemetry.health_all_ok(), lambda ok: ok, 10)
    seen["health"] = health
    seen["position"] = await first(drone.telemetry.position(), lambda p: True, 5)
    seen["attitude"] = await first(drone.telemetry.attitude_euler(), lambda a: True, 5)
    seen["in_air_before"] = await first(drone.telemetry.in_air(), lambda a: True, 5)
    home = await first(drone.telemetry.home(), lambda h: True, 5)
    seen["home"] = home

    await asyncio.wait_for(drone.action.arm(), 10)
    seen["armed"] = await first(drone.telemetry.armed(), lambda a: a, 5)
    takeoff_alt = await asyncio.wait_for(drone.action.get_takeoff_altitude(), 10)
    seen["takeoff_alt"] = takeoff_alt
    await asyncio.wait_for(drone.action.takeoff(), 10)
    pos = await first(drone.telemetry.position(), lambda p: p.relative_altitude_m > takeoff_alt - 0.2, 30)
    seen["takeoff_reached_m"] = pos.relative_altitude_m
    seen["in_air"] = await first(drone.telemetry.in_air(), lambda a: a, 10)

    deg_per_m_lat = 1.0 / 111_320.0
    deg_per_m_lon = 1.0 / (111_320.0 * math.cos(math.radians(home.latitude_deg)))
    plan = [waypoint(home.latitude_deg + n * deg_per_m_lat, home.longitude_deg + e * deg_per_m_lon, 2.5, 1.5)
            for n, e in ((2.0, 0.0), (2.0, 2.0), (0.0, 2.0))]
    await asyncio.wait_for(drone.mission.set_return_to_launch_after_mission(False), 10)
    await asyncio.wait_for(drone.mission.upload_mission(MissionPlan(plan)), 20)
    downloaded = await asyncio.wait_for(drone.mission.download_mission(), 20)
    seen["uploaded"], seen["downloaded"] = plan, downloaded.mission_items
    await asyncio.wait_for(drone.mission.start_mission(), 10)
    progress = []

    def done(p: Any) -> bool:
        progress.append((p.current, p.total))
        return p.current == p.total

    await first(drone.mission.mission_progress(), done, 60)
    seen["progress"] = progress
    seen["finished"] = await asyncio.wait_for(drone.mission.is_mission_finished(), 10)

    seen["param_before"] = await asyncio.wait_for(drone.param.get_param_float("MIS_TAKEOFF_ALT"), 10)
    await asyncio.wait_for(drone.param.set_param_float("MIS_TAKEOFF_ALT", 3.5), 10)
    seen["param_set"] = await asyncio.wait_for(drone.param.get_param_float("MIS_TAKEOFF_ALT"), 10)
    await asyncio.wait_for(drone.param.set_param_float("MIS_TAKEOFF_ALT", seen["param_before"]), 10)
    seen["param_restored"] = await asyncio.wait_for(drone.param.get_param_float("MIS_TAKEOFF_ALT"), 10)

    await asyncio.wait_for(drone.action.land(), 10)
    seen["landed"] = not await first(drone.telemetry.in_air(), lambda a: not a, 40)
    seen["disarmed"] = not await first(drone.telemetry.armed(), lambda a: not a, 20)
    return seen


@pytest.mark.timeout(150)
def test_mavsdk_grpc_flies_the_vehicle(vehicle_process) -> None:  # noqa: ANN001
    vp = vehicle_process()
    seen = asyncio.run(asyncio.wait_for(fly(vp.port, free_port(kind=socket.SOCK_STREAM)), 140))
    assert seen["health_all_ok"] is True
    home, pos = seen["home"], seen["position"]
    assert home.latitude_deg == pytest.approx(37.2939, abs=1e-6)
    assert home.longitude_deg == pytest.approx(126.9754, abs=1e-6)
    assert pos.relative_altitude_m == pytest.approx(0.0, abs=0.1)
    assert abs(seen["attitude"].roll_deg) < 2.0 and seen["in_air_before"] is False
    assert seen["takeoff_alt"] == pytest.approx(2.5)
    assert seen["takeoff_reached_m"] == pytest.approx(2.5, abs=0.3)
    assert len(seen["downloaded"]) == 3
    for up, down in zip(seen["uploaded"], seen["downloaded"], strict=True):
        assert down.latitude_deg == pytest.approx(up.latitude_deg, abs=1e-6)
        assert down.longitude_deg == pytest.approx(up.longitude_deg, abs=1e-6)
        assert down.relative_altitude_m == pytest.approx(up.relative_altitude_m, abs=1e-3)
        assert down.speed_m_s == pytest.approx(up.speed_m_s, abs=1e-3)
    assert seen["progress"][-1] == (3, 3) and seen["finished"] is True
    assert (seen["param_before"], seen["param_set"], seen["param_restored"]) == pytest.approx((2.5, 3.5, 2.5))
    assert seen["landed"] and seen["disarmed"]
