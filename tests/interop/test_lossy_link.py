"""Missions and parameters through a lossy link, with the real vehicle and real clients.

``tests/interop/lossy_proxy.py`` sits between one ``sim-vehicle`` and one client. The drop patterns are
FIXED (every 5th transfer datagram each way, offset so that both directions lose), so these tests cannot
fail by chance; bench/lossy_mission.py runs the seeded random trials.
"""

from __future__ import annotations

import asyncio
import socket
from collections.abc import Iterator
from typing import Any

import pytest

from gcs.client import Vehicle
from gcs.client.errors import MissionError
from link.mission import MissionTimeouts
from tests.interop.conftest import free_port
from tests.interop.lossy_clients import make_mission, run_gcs, run_mavsdk, run_pymavlink, same_items
from tests.interop.lossy_proxy import LossyProxy, PatternDrop, PredicateDrop

TRANSFER = ("MISSION_COUNT", "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ITEM_INT", "MISSION_ITEM",
            "MISSION_ACK", "MISSION_REQUEST_LIST", "MISSION_CLEAR_ALL")


@pytest.fixture
def lossy(vehicle_process: Any) -> Iterator[tuple[LossyProxy, int]]:
    """A vehicle (real time) sending through a proxy; yields (proxy, the client's udpin port)."""
    client_port = free_port()
    proxy = LossyProxy(client_port)
    try:
        vehicle_process(port=proxy.vehicle_port, speed="1")
        yield proxy, client_port
    finally:
        proxy.stop()


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize("client", ["gcs", "pymavlink", "mavsdk"])
def test_mission_round_trip_through_a_fixed_drop_pattern(lossy: tuple[LossyProxy, int], client: str) -> None:
    proxy, port = lossy
    proxy.set_drops(to_client=PatternDrop("....x", only=TRANSFER), to_vehicle=PatternDrop("..x..", only=TRANSFER))
    items = make_mission(7, 40)
    if client == "gcs":
        ok, detail = run_gcs(port, items)
    elif client == "pymavlink":
        ok, detail = run_pymavlink(port, items)
    else:
        pytest.importorskip("mavsdk_grpc")
        ok, detail = run_mavsdk(port, free_tcp_port(), items)
    assert ok, detail
    for direction in ("to_client", "to_vehicle"):  # the loss was real, both ways
        dropped = proxy.counts[direction].dropped_names
        assert sum(dropped.get(n, 0) for n in TRANSFER) >= 10, (direction, dropped)


async def _connect(port: int) -> Vehicle:
    return await Vehicle.connect(f"udpin://127.0.0.1:{port}", timeout_s=20.0)


def test_an_upload_reported_failed_is_not_held_by_the_vehicle(lossy: tuple[LossyProxy, int]) -> None:
    """Every MISSION_ACK to the client is lost: the vehicle stores the upload, the client (1.5 s of
    silence) reports MissionError; afterwards the vehicle must still hold the previous mission."""
    proxy, port = lossy
    old, new = make_mission(1, 5), make_mission(2, 30)

    async def run() -> list[Any]:
        v = await _connect(port)
        try:
            await asyncio.wait_for(v.upload_mission(old), 30)
            proxy.set_drops(to_client=PredicateDrop(lambda names: "MISSION_ACK" in names))
            with pytest.raises(MissionError, match="no MISSION_ACK within 1.5 s of the last item; cancelled"):
                await asyncio.wait_for(v.upload_mission(new, timeouts=MissionTimeouts(silence_s=1.5)), 30)
            proxy.set_drops(to_client=PatternDrop("."))
            return await asyncio.wait_for(v.download_mission(), 30)
        finally:
            await v.close()

    held = asyncio.run(run())
    assert proxy.counts["to_client"].dropped_names.get("MISSION_ACK", 0) >= 2  # the ACK and its repeats
    assert same_items(held, old) == ""


def test_a_cancelled_upload_task_is_cancelled_on_the_vehicle(lossy: tuple[LossyProxy, int]) -> None:
    """A 250-item upload whose items stop reaching the vehicle after 60 is cancelled by its caller: the
    vehicle drops it (keeps the old mission) and the next operation starts at once."""
    proxy, port = lossy
    old, big, after = make_mission(3, 4), make_mission(4, 250), make_mission(5, 12)
    passed = [0]

    def items_after_60(names: list[str]) -> bool:
        if "MISSION_ITEM_INT" not in names:
            return False
        passed[0] += 1
        return passed[0] > 60

    async def run() -> tuple[list[Any], list[Any]]:
        v = await _connect(port)
        try:
            await asyncio.wait_for(v.upload_mission(old), 30)
            proxy.set_drops(to_vehicle=PredicateDrop(items_after_60))
            task = asyncio.create_task(v.upload_mission(big))
            for _ in range(200):  # until the vehicle has asked for item 60 (bounded: 20 s)
                await asyncio.sleep(0.1)
                if v.mission.client is not None and v.mission.client.progress[0] > 60:
                    break
            task.cancel()
            with pytest.raises(asyncio.CancelledError):
                await task
            proxy.set_drops(to_vehicle=PatternDrop("."))
            held = await asyncio.wait_for(v.download_mission(), 30)
            await asyncio.wait_for(v.upload_mission(after), 30)  # no "already running"
            return held, await asyncio.wait_for(v.download_mission(), 30)
        finally:
            await v.close()

    held, now = asyncio.run(run())
    assert passed[0] > 60
    assert same_items(held, old) == ""
    assert same_items(now, after) == ""


PARAMS = ("PARAM_VALUE", "PARAM_REQUEST_READ", "PARAM_REQUEST_LIST")


def test_gcs_client_param_list_completes_through_a_fixed_drop_pattern(lossy: tuple[LossyProxy, int]) -> None:
    proxy, port = lossy
    proxy.set_drops(to_client=PatternDrop("....x", only=PARAMS), to_vehicle=PatternDrop("..x..", only=PARAMS))
    counts: list[int] = []

    async def run() -> dict[str, float]:
        v = await _connect(port)
        try:
            values = await asyncio.wait_for(v.get_all_params(), 60)
            counts.append(len(v.param.client.values) if v.param.client else 0)
            return values
        finally:
            await v.close()

    values = asyncio.run(run())
    dropped = proxy.counts["to_client"].dropped_names.get("PARAM_VALUE", 0)
    assert dropped >= 10, proxy.counts["to_client"].dropped_names
    assert len(values) > 50 and len(values) == counts[0]
    assert values["SYS_AUTOSTART"] == 4001.0 and "MIS_TAKEOFF_ALT" in values


def test_mavproxy_param_fetch_completes_through_a_fixed_drop_pattern(lossy: tuple[LossyProxy, int],
                                                                      tmp_path: Any) -> None:
    from tests.interop.mavproxy_driver import MavProxy

    proxy, port = lossy
    proxy.set_drops(to_client=PatternDrop("....x", only=PARAMS), to_vehicle=PatternDrop("..x..", only=PARAMS))
    mp = MavProxy(port, tmp_path / "mavproxy")
    try:
        mp.expect(r"Detected vehicle 1:1 on link 0", 20, "heartbeat from sysid 1 compid 1")
        first = int(mp.expect(r"Received (\d+) parameters$", 60, "the parameter list at connection")[1])
        again = int(mp.command("param fetch", r"Received (\d+) parameters$", 60, "param fetch")[1])
    finally:
        mp.close()
    assert first > 50 and again == first
    assert proxy.counts["to_client"].dropped_names.get("PARAM_VALUE", 0) >= 10
