"""Fence and rally through ``gcs.client`` against a real ``sim-vehicle`` process: round trips, refusals by the
library (nothing sent) and by the vehicle (an error MISSION_ACK, the stored fence kept), and a breach flight
with the STATUSTEXT, the action (GF_ACTION 5: land) and SYS_STATUS's GEOFENCE bits before and after."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from dataclasses import replace

import pytest

from gcs.client import MissionError, Vehicle
from gcs.client.geofence import Circle, FenceError, Polygon, RallyPoint, circle_enu, polygon_enu, rally_point_enu
from link.dialect import mav
from link.mission import FENCE
from link.mission.fence import fence_items
from tests.gcs.test_client import bounded, wait_state
from tests.interop.conftest import VehicleProc, vehicle_process  # noqa: F401  (fixture)

GEOFENCE = mav.MAV_SYS_STATUS_GEOFENCE


async def fence_bits(v: Vehicle) -> tuple[bool, bool, bool]:
    """The next SYS_STATUS's GEOFENCE (present, enabled, healthy)."""
    async def first() -> tuple[bool, bool, bool]:
        async for m in v.messages("SYS_STATUS"):
            return (bool(m.onboard_control_sensors_present & GEOFENCE),
                    bool(m.onboard_control_sensors_enabled & GEOFENCE),
                    bool(m.onboard_control_sensors_health & GEOFENCE))
        raise AssertionError("vehicle closed")
    return await bounded(first(), 5.0)


async def bits_become(v: Vehicle, want: tuple[bool, bool, bool], timeout_s: float = 8.0) -> None:
    got = None
    for _ in range(int(timeout_s * 4) + 1):  # SYS_STATUS comes at 1 Hz of simulation time (4 Hz at --speed 4)
        got = await fence_bits(v)
        if got == want:
            return
    pytest.fail(f"SYS_STATUS GEOFENCE bits {got}, expected {want}")


def test_fence_and_rally_round_trip_and_refusals(vehicle_process: Callable[..., VehicleProc]) -> None:  # noqa: F811
    vp = vehicle_process()

    async def main() -> None:
        async with await bounded(Vehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=10), 12) as v:
            s = await wait_state(v, lambda s: s.home is not None, 6.0, "home")
            home = s.home
            assert home is not None
            assert await fence_bits(v) == (False, False, True)
            regions = [circle_enu(home, 0, 0, 40.0), polygon_enu(home, [(-5, -5), (5, -5), (5, 5)], inclusion=False)]
            await bounded(v.mission.upload_fence(regions), 12)
            got = await bounded(v.mission.download_fence(), 12)
            assert [type(r) for r in got] == [Circle, Polygon] and [r.inclusion for r in got] == [True, False]
            assert isinstance(got[0], Circle) and got[0].radius_m == 40.0
            assert got[0].lat_deg == pytest.approx(home.lat_deg, abs=1e-7)
            await bits_become(v, (True, True, True))
            points = [rally_point_enu(home, 10, 0, 5.0), rally_point_enu(home, 0, -10, 7.0)]
            await bounded(v.mission.upload_rally(points), 12)
            back = await bounded(v.mission.download_rally(), 12)
            assert [p.alt_m for p in back] == [5.0, 7.0] and isinstance(back[0], RallyPoint)

            # refused by the library: nothing is sent
            for bad in (Circle(home.lat_deg, home.lon_deg, 0.0), Circle(home.lat_deg, home.lon_deg, math.nan),
                        Polygon(((home.lat_deg, home.lon_deg), (home.lat_deg + 1e-4, home.lon_deg)))):
                with pytest.raises(FenceError):
                    await v.mission.upload_fence([bad])
            # refused by the vehicle: items the library would not build, sent raw
            raw = fence_items([regions[0]])
            for items, code in (([replace(raw[0], param1=-1.0)], "INVALID_PARAM1"),
                                ([replace(raw[0], command=mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                          param1=2.0)] * 2, "INVALID_PARAM1")):
                items = [replace(it, seq=i) for i, it in enumerate(items)]
                with pytest.raises(MissionError, match=f"fence upload failed: MAV_MISSION_{code}"):
                    await bounded(v.upload_mission(items, mission_type=FENCE), 12)
            assert len(await bounded(v.mission.download_fence(), 12)) == 2  # the stored fence, whole
            assert any(t.text.startswith("Geofence refused: item 0") for t in v.state.statustext)

            await bounded(v.clear_mission(mission_type=FENCE), 12)
            assert await bounded(v.mission.download_fence(), 12) == []
            await bits_become(v, (False, False, True))
            assert len(await bounded(v.mission.download_rally(), 12)) == 2  # clearing the fence left the rally

    asyncio.run(main())


def test_a_breach_flight_lands_with_gf_action_5(vehicle_process: Callable[..., VehicleProc]) -> None:  # noqa: F811
    vp = vehicle_process()

    async def main() -> None:
        async with await bounded(Vehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=10), 12) as v:
            s = await wait_state(v, lambda s: s.home is not None and s.mode == "AUTO.LOITER", 6.0, "home")
            assert s.home is not None
            await bounded(v.set_param("GF_ACTION", 5))
            await bounded(v.mission.upload_fence([circle_enu(s.home, 0, 0, 3.0)]), 12)
            await bits_become(v, (True, True, True))
            await bounded(v.arm())
            await bounded(v.takeoff(2.0))
            await wait_state(v, lambda s: s.landed_state == "IN_AIR" and s.mode == "AUTO.LOITER", 20.0, "takeoff")
            await bounded(v.goto(8.0, 0.0, 2.0))
            await wait_state(v, lambda s: any(t.text == "Geofence: approaching or outside geofence"
                                              for t in s.statustext), 20.0, "the breach STATUSTEXT")
            s = await wait_state(v, lambda s: s.mode == "AUTO.LAND", 5.0, "AUTO.LAND")
            assert any(t.text == "Failsafe activated: switching to Land" and t.severity == mav.MAV_SEVERITY_CRITICAL
                       for t in s.statustext)
            assert s.position_enu is not None and 2.5 < s.position_enu[0] < 5.5
            await bits_become(v, (True, True, False))
            await wait_state(v, lambda s: s.landed_state == "ON_GROUND", 30.0, "landed")
            texts = [t.text for t in v.state.statustext]
            assert texts.count("Geofence: approaching or outside geofence") == 1, texts

    asyncio.run(main())
