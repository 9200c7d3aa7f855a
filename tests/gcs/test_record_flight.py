"""End to end: the client flies the real vehicle while recording; the MCAP file reads back and scores.

Arm, take off, go to the objective (1, 1, 1) m, hold it under a 3-5 m/s gust from 225 deg, land. Then the
recording is read with ``gcs.recorder.read_topics`` and scored with ``controllers.metrics.hover_score`` on
vehicle time (LOCAL_POSITION_NED ``time_boot_ms``) over the gust window found from WIND_COV, as
docs/architecture.md defines it.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest

from controllers.metrics import hover_score
from gcs.client import Vehicle
from gcs.recorder import Recorder
from gcs.recorder.reader import columns, read_topics
from link.frames import ned_to_enu
from tests.interop.conftest import vehicle_process  # noqa: F401  (fixture)

OBJECTIVE = (1.0, 1.0, 1.0)


async def fly(port: int, path: Path) -> None:
    with Recorder(path) as rec:
        v = await asyncio.wait_for(Vehicle.connect(f"udpin://127.0.0.1:{port}", recorder=rec), 15)
        try:
            await asyncio.wait_for(v.arm(), 5)
            await asyncio.wait_for(v.takeoff(1.0), 5)
            await asyncio.sleep(2.0)  # 8 s of vehicle time at --speed 4: climbed
            v.set_objective(*OBJECTIVE)
            await asyncio.wait_for(v.goto(*OBJECTIVE), 5)
            await asyncio.sleep(2.0)
            await asyncio.wait_for(v.gust(3.0, 5.0, 225.0, 20.0), 5)  # 20 s of vehicle time
            await asyncio.sleep(6.0)
            await asyncio.wait_for(v.land(), 5)
            await asyncio.sleep(1.0)
        finally:
            await v.close()


@pytest.mark.timeout(90)
def test_recorded_flight_reads_back_and_scores(vehicle_process, tmp_path: Path) -> None:  # noqa: ANN001, F811
    vp = vehicle_process()
    path = tmp_path / "flight.mcap"
    asyncio.run(asyncio.wait_for(fly(vp.port, path), 80))
    topics = read_topics(path)
    for topic in ("/mavlink/HEARTBEAT", "/mavlink/LOCAL_POSITION_NED", "/mavlink/WIND_COV", "/gcs/tx/HEARTBEAT",
                  "/gcs/tx/COMMAND_LONG", "/mavlink/raw", "/gcs/events", "/gcs/location", "/gcs/tf"):
        assert topics.get(topic), f"{topic} missing"
    kinds = [obj["kind"] for _, _, obj in topics["/gcs/events"]]
    assert "objective" in kinds and "gust" in kinds and kinds.count("command") >= 4
    assert all(obj["_sysid"] == 1 for _, _, obj in topics["/mavlink/HEARTBEAT"])  # never our own heartbeat

    lp = columns(topics["/mavlink/LOCAL_POSITION_NED"], ["time_boot_ms", "x", "y", "z"])
    t0 = lp["time_boot_ms"][0]
    t_s = (lp["time_boot_ms"] - t0) / 1000.0
    pos_enu = ned_to_enu(np.stack([lp["x"], lp["y"], lp["z"]], axis=1))
    wc = columns(topics["/mavlink/WIND_COV"], ["time_usec", "wind_x", "wind_y"])
    wind_t = wc["time_usec"] / 1e6 - t0 / 1000.0
    objective = next(obj["data"]["enu_m"] for _, _, obj in topics["/gcs/events"] if obj["kind"] == "objective")
    hs = hover_score(t_s, pos_enu, tuple(objective), wind_t_s=wind_t,
                     wind_h_speed_m_s=np.hypot(wc["wind_x"], wc["wind_y"]))
    gust_len = hs.window_s[1] - hs.window_s[0]
    assert 15.0 < gust_len <= 20.5, hs.window_s  # the gust window, in vehicle time, found from WIND_COV
    assert hs.objective_enu_m == list(OBJECTIVE)
    assert hs.rms_3d_m < 0.3 and hs.max_abs_m < 0.6, hs
    speeds = np.hypot(wc["wind_x"], wc["wind_y"])
    assert speeds.max() <= 5.0 + 1e-6 and np.count_nonzero(speeds > 2.9) > 50
