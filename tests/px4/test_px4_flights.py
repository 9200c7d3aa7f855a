"""Real PX4 flies our Iris (``make test-px4``; skipped without a PX4 build, see conftest.py).

1. The issue's sequence with MAVSDK-Python (gRPC): connect, health (global/home OK, armable), take off to
   2.5 m, land, auto-disarm, 20 s on the ground (PX4's GPS drift checks run there), then upload 3 waypoints,
   start the mission and fly it to the end (RTL after it, land, disarm). No STATUSTEXT of warning severity or
   worse on the way: with white GPS noise PX4 said "GPS Horizontal Pos Drift too high" after landing and
   refused the mission; with a fix from t = 0, "Preflight Fail: no heading reference" at boot.
2. ``gcs experiment --connect``, default flags: PX4 (no CTL_LAW) is flown once as ``px4``, settles, takes
   the gust through the bridge, is scored and lands.
"""

from __future__ import annotations

import asyncio
import json
import math
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from tests.interop.aio import first
from tests.px4.conftest import API_PORT, GCS_PORT, Px4Sitl

WARNING_OR_WORSE = ("WARNING", "ERROR", "CRITICAL", "ALERT", "EMERGENCY")


async def _mission_sequence(grpc_port: int) -> dict[str, Any]:
    from mavsdk_grpc import System
    from mavsdk_grpc.mission import MissionItem, MissionPlan

    seen: dict[str, Any] = {"texts": []}
    drone = System(port=grpc_port)
    await asyncio.wait_for(drone.connect(system_address=f"udpin://127.0.0.1:{API_PORT}"), 30)
    await first(drone.core.connection_state(), lambda s: s.is_connected, 60)

    async def texts() -> None:
        async for t in drone.telemetry.status_text():
            seen["texts"].append((t.type.name, t.text))

    watcher = asyncio.ensure_future(texts())
    try:
        await first(drone.telemetry.health(),
                    lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable, 60)
        home = await first(drone.telemetry.home(), lambda h: True, 10)
        await drone.action.set_takeoff_altitude(2.5)
        await drone.action.arm()
        await drone.action.takeoff()
        seen["climbed"] = await first(drone.telemetry.position(), lambda p: p.relative_altitude_m > 2.3, 60)
        await asyncio.sleep(3)
        await drone.action.land()
        await first(drone.telemetry.armed(), lambda a: not a, 90)
        await asyncio.sleep(20)  # on the ground, where PX4 runs its GPS drift checks
        seen["health_after_landing"] = await first(drone.telemetry.health(), lambda h: True, 5)
        lat, lon = home.latitude_deg, home.longitude_deg
        dn = 1 / 111_320
        de = dn / math.cos(math.radians(lat))
        nan = math.nan
        items = [MissionItem(lat + n * dn, lon + e * de, 5.0, 3.0, True, nan, nan, MissionItem.CameraAction.NONE,
                             nan, nan, 1.0, nan, nan, MissionItem.VehicleAction.NONE)
                 for n, e in ((10, 0), (10, 10), (0, 10))]
        await drone.mission.set_return_to_launch_after_mission(True)
        await drone.mission.upload_mission(MissionPlan(items))
        await drone.action.arm()
        await drone.mission.start_mission()
        seen["progress"] = await first(drone.mission.mission_progress(), lambda p: p.current == p.total, 180)
        await first(drone.telemetry.armed(), lambda a: not a, 180)
        seen["far"] = await first(drone.telemetry.position(), lambda p: True, 5)
    finally:
        watcher.cancel()
    return seen


@pytest.mark.timeout(600)
def test_px4_flies_a_mission_on_our_iris_without_warnings(px4_iris: Px4Sitl) -> None:
    from tests.interop.conftest import free_port

    seen = asyncio.run(asyncio.wait_for(_mission_sequence(free_port(kind=socket.SOCK_STREAM)), 540))
    assert seen["climbed"].relative_altitude_m > 2.3
    assert seen["health_after_landing"].is_global_position_ok
    assert seen["progress"].total == 3 and seen["progress"].current == 3
    texts = seen["texts"]
    assert any("Mission finished" in t for _, t in texts), texts
    bad = [(sev, t) for sev, t in texts if sev in WARNING_OR_WORSE]
    assert bad == [], bad
    console = px4_iris.px4_text()
    assert "Preflight" not in console and "DENIED" not in console.upper(), console[-3000:]


@pytest.mark.timeout(600)
def test_gcs_experiment_flies_px4_once_as_px4(px4_iris: Px4Sitl, tmp_path: Path) -> None:
    out = tmp_path / "exp"
    doc_path = tmp_path / "exp.json"
    proc = subprocess.run(
        [sys.executable, "-m", "gcs", "experiment", "--connect", f"udpin://127.0.0.1:{GCS_PORT}", "--out", str(out),
         "--json", str(doc_path)], capture_output=True, text=True, timeout=500)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "flown once as 'px4'" in proc.stdout + proc.stderr
    doc = json.loads(doc_path.read_text())
    assert list(doc["laws"]) == ["px4"]
    r = doc["laws"]["px4"]
    assert r["status"] == "ok" and r["law_set"] is False, r
    assert r["settled_by"] in ("radius", "still") and r["settled_off_m"] < 0.5
    tl = r["timeline_s"]
    assert tl["settled"] <= tl["gust_start"] < tl["land"] < tl["landed"]
    h = r["hover"]
    assert h is not None and math.isfinite(h["rms_3d_m"]) and 0.0 < h["rms_3d_m"] < 1.0, h
    assert (out / "px4.mcap").stat().st_size > 0
