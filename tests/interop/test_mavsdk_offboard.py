"""MAVSDK-Python (the gRPC API, `mavsdk-grpc` with its bundled mavsdk_server) flies the vehicle in OFFBOARD.

Arm, take off, stream `offboard.set_position_ned` before `offboard.start()` (PX4 and our vehicle refuse
OFFBOARD without recent set-points), fly to 2 m north, 1 m east, 3 m up, see LOCAL_POSITION_NED
(`telemetry.position_velocity_ned`) come within 0.3 m of it, `offboard.stop()` (back to Hold), land,
disarmed. Every step is bounded by a timeout, and the mavsdk_server process that `System()` starts is
killed and reaped at the end, whatever happened.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import socket
import subprocess
from collections.abc import AsyncIterator, Callable
from typing import Any, TypeVar

import pytest

from tests.interop.conftest import free_port

mavsdk_grpc = pytest.importorskip("mavsdk_grpc")
from mavsdk_grpc import System  # noqa: E402
from mavsdk_grpc.offboard import PositionNedYaw  # noqa: E402
from mavsdk_grpc.telemetry import FlightMode  # noqa: E402

T = TypeVar("T")

TARGET_NED_M = (2.0, 1.0, -3.0)  # 2 m north, 1 m east, 3 m above the local origin (home)
TOLERANCE_M = 0.3


async def first(stream: AsyncIterator[T], pred: Callable[[T], bool], timeout: float, what: str) -> T:
    """The first item of an async stream that satisfies pred, within timeout seconds."""
    last: list[T] = []

    async def scan() -> T:
        async for item in stream:
            last[:] = [item]
            if pred(item):
                return item
        raise AssertionError(f"{what}: stream ended")

    try:
        return await asyncio.wait_for(scan(), timeout)
    except TimeoutError:
        shown = last[0] if last else None
        raise AssertionError(f"{what}: not seen within {timeout} s, last {shown}") from None


async def bounded(what: str, aw: Any, timeout: float = 10.0) -> Any:
    try:
        return await asyncio.wait_for(aw, timeout)
    except TimeoutError:
        raise AssertionError(f"{what}: no answer within {timeout} s") from None


def distance_m(pos: Any, target: tuple[float, float, float]) -> float:
    return math.dist((pos.north_m, pos.east_m, pos.down_m), target)


async def fly(drone: System, port: int) -> dict[str, Any]:
    seen: dict[str, Any] = {}
    await bounded("connect", drone.connect(system_address=f"udpin://127.0.0.1:{port}"), 20)
    tel, action, offboard = drone.telemetry, drone.action, drone.offboard
    await first(drone.core.connection_state(), lambda s: s.is_connected, 20, "connected")
    await first(tel.health(), lambda h: h.is_local_position_ok and h.is_home_position_ok and h.is_armable, 20,
                "health")

    await bounded("arm", action.arm())
    await first(tel.armed(), lambda a: a, 5, "armed")
    await bounded("takeoff", action.takeoff())
    await first(tel.position(), lambda p: p.relative_altitude_m > 2.3, 30, "takeoff altitude")
    await first(tel.flight_mode(), lambda m: m == FlightMode.HOLD, 15, "hold after takeoff")
    attitude = await first(tel.attitude_euler(), lambda a: True, 5, "attitude")
    yaw_deg = attitude.yaw_deg  # keep the heading: only the position moves

    north, east, down = TARGET_NED_M
    await bounded("set_position_ned", offboard.set_position_ned(PositionNedYaw(north, east, down, yaw_deg)))
    await bounded("offboard.start", offboard.start())
    seen["mode_offboard"] = await first(tel.flight_mode(), lambda m: m == FlightMode.OFFBOARD, 5, "OFFBOARD")
    seen["active"] = await bounded("is_active", offboard.is_active())
    pv = await first(tel.position_velocity_ned(),
                     lambda p: distance_m(p.position, TARGET_NED_M) < TOLERANCE_M,
                     30, f"within {TOLERANCE_M} m of {TARGET_NED_M}")
    seen["reached"] = pv.position
    # Still there a moment later: it holds the set-point rather than flying through it.
    await asyncio.sleep(1.0)
    seen["held"] = (await first(tel.position_velocity_ned(), lambda p: True, 5, "position")).position
    seen["mode_still_offboard"] = await first(tel.flight_mode(), lambda m: True, 5, "flight mode")

    await bounded("offboard.stop", offboard.stop())
    seen["mode_after_stop"] = await first(tel.flight_mode(), lambda m: m == FlightMode.HOLD, 5,
                                          "hold after stop")
    seen["active_after_stop"] = await bounded("is_active", offboard.is_active())

    await bounded("land", action.land())
    seen["in_air_after"] = await first(tel.in_air(), lambda a: not a, 40, "in_air false")
    seen["armed_after"] = await first(tel.armed(), lambda a: not a, 20, "disarmed")
    return seen


def stop_mavsdk_server(drone: System) -> None:
    proc = getattr(drone, "_server_process", None)
    if isinstance(proc, subprocess.Popen):
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
        proc.wait(timeout=5)  # reaped; its log thread ends on EOF of the pipe


@pytest.mark.timeout(120)
@pytest.mark.filterwarnings("ignore:path is deprecated:DeprecationWarning")  # mavsdk_grpc's importlib use
def test_mavsdk_grpc_offboard_position(vehicle_process) -> None:  # noqa: ANN001
    vp = vehicle_process()
    drone = System(port=free_port(kind=socket.SOCK_STREAM))  # its own gRPC port: no clash with other servers
    try:
        seen = asyncio.run(asyncio.wait_for(fly(drone, vp.port), 100))
    finally:
        stop_mavsdk_server(drone)

    assert seen["mode_offboard"] == FlightMode.OFFBOARD and seen["active"] is True
    assert distance_m(seen["reached"], TARGET_NED_M) < TOLERANCE_M
    assert distance_m(seen["held"], TARGET_NED_M) < TOLERANCE_M, vars(seen["held"])
    assert seen["mode_still_offboard"] == FlightMode.OFFBOARD
    assert seen["mode_after_stop"] == FlightMode.HOLD and seen["active_after_stop"] is False
    assert seen["in_air_after"] is False and seen["armed_after"] is False
