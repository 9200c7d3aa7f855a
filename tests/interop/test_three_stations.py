"""Three ground stations at once on one ``sim-vehicle``, each on its own ``--out``: MAVProxy, MAVSDK-Python
(gRPC) and ``gcs.client``. Each sees the others' effects (a parameter set, a mission upload, arm and
disarm); every command gets exactly one final COMMAND_ACK addressed to its sender; each link loses < 1 %
of the vehicle's frames (sequence gaps in what reaches each client's socket; gcs.client's own count too). A
lossless ``LossyProxy`` in front of each client taps what it sends and receives.
"""

from __future__ import annotations

import asyncio
import socket
import threading
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs.client import Vehicle
from tests.interop.conftest import free_port
from tests.interop.lossy_clients import make_mission, same_items
from tests.interop.lossy_proxy import LossyProxy
from tests.interop.mavproxy_driver import MavProxy

mavsdk_grpc = pytest.importorskip("mavsdk_grpc")
from mavsdk_grpc import System  # noqa: E402
from mavsdk_grpc.mission_raw import MissionItem as RawItem  # noqa: E402

PROMPT = r"(?:[A-Z_]+> )*"


class Tap:
    """Decodes one link's datagrams: commands the client sent, final ACKs it received, vehicle seq gaps."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._rx = mavlink.MAVLink(None)
        self._tx = mavlink.MAVLink(None)
        for m in (self._rx, self._tx):
            m.robust_parsing = True
        self.sender: tuple[int, int] | None = None  # the client's (sysid, compid), from its first command
        self.commands: dict[int, int] = defaultdict(int)  # command id -> first transmissions
        self.acks: dict[tuple[int, int, int], int] = defaultdict(int)  # (command, target sys, target comp)
        self.frames = self.gaps = 0
        self._last_seq: int | None = None

    def __call__(self, direction: str, data: bytes) -> None:
        with self._lock:
            if direction == "to_vehicle":
                for m in self._tx.parse_buffer(data) or []:
                    kind = m.get_type()
                    if kind in ("COMMAND_LONG", "COMMAND_INT"):
                        self.sender = (m.get_srcSystem(), m.get_srcComponent())
                        if kind == "COMMAND_INT" or m.confirmation == 0:
                            self.commands[m.command] += 1
                return
            for m in self._rx.parse_buffer(data) or []:
                if m.get_srcSystem() != 1 or m.get_srcComponent() != 1:
                    continue
                seq = m.get_seq()
                if self._last_seq is not None:
                    self.gaps += (seq - self._last_seq - 1) % 256
                self._last_seq, self.frames = seq, self.frames + 1
                if m.get_type() == "COMMAND_ACK" and m.result != mavlink.MAV_RESULT_IN_PROGRESS:
                    self.acks[(m.command, m.target_system, m.target_component)] += 1


async def first(stream: Any, pred: Any, timeout: float) -> Any:
    async def scan() -> Any:
        async for item in stream:
            if pred(item):
                return item
        raise AssertionError("stream ended")

    return await asyncio.wait_for(scan(), timeout)


async def until(pred: Any, timeout_s: float, what: str) -> None:
    for _ in range(int(timeout_s / 0.05)):
        if pred():
            return
        await asyncio.sleep(0.05)
    raise AssertionError(f"not within {timeout_s} s: {what}")


def test_three_ground_stations_see_each_other_and_get_their_own_acks(vehicle_process: Any, tmp_path: Path) -> None:
    taps = {name: Tap() for name in ("mavproxy", "mavsdk", "gcs")}
    proxies = {name: LossyProxy(free_port(), tap=tap) for name, tap in taps.items()}
    try:
        outs = [a for p in list(proxies.values())[1:] for a in ("--out", f"udpout://127.0.0.1:{p.vehicle_port}")]
        vehicle_process(*outs, port=proxies["mavproxy"].vehicle_port, speed="1")
        mp = MavProxy(proxies["mavproxy"].client_addr[1], tmp_path / "mavproxy")
        try:
            asyncio.run(asyncio.wait_for(_fly(mp, proxies), 240))
            # MAVProxy's own loss figure is not asserted: it counts what its single Python thread failed to
            # read in time (0.0 % on an idle machine, 5-17 % with two CPU hogs, while its tap saw no gap)
            m = mp.command("link", r"link 1 OK \((\d+) packets, .* (\d+\.\d)% loss", 5, "MAVProxy's link status")
            assert int(m[1]) > 500, m[0]
        finally:
            mp.close()
    finally:
        for p in proxies.values():
            p.stop()
    for name, tap in taps.items():
        assert tap.frames > 500, (name, tap.frames)
        assert tap.gaps / (tap.frames + tap.gaps) < 0.01, (name, tap.gaps, tap.frames)
        assert tap.sender is not None and tap.commands, name
        for command, n in tap.commands.items():
            own = tap.acks.get((command, *tap.sender), 0)
            assert own == n, f"{name} sent command {command} {n} time(s), got {own} final ACK(s) addressed to it"
    senders = {tap.sender for tap in taps.values()}
    assert len(senders) == 3, senders  # three distinct ground stations


async def _fly(mp: MavProxy, proxies: dict[str, LossyProxy]) -> None:
    await asyncio.to_thread(mp.expect, r"Received (\d+) parameters$", 30, "MAVProxy's parameter list")
    v = await Vehicle.connect(f"udpin://127.0.0.1:{proxies['gcs'].client_addr[1]}", timeout_s=20.0)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        grpc_port = s.getsockname()[1]
    drone = System(port=grpc_port)
    try:
        mavsdk_url = f"udpin://127.0.0.1:{proxies['mavsdk'].client_addr[1]}"
        await asyncio.wait_for(drone.connect(system_address=mavsdk_url), 30)
        await first(drone.core.connection_state(), lambda st: st.is_connected, 30)
        await first(drone.telemetry.health(), lambda h: h.is_armable, 30)

        # gcs.client sets a parameter: MAVProxy and MAVSDK read the new value
        await v.set_param("MIS_TAKEOFF_ALT", 3.5)
        await asyncio.to_thread(mp.poll, "param show MIS_TAKEOFF_ALT", r"MIS_TAKEOFF_ALT\s+(\S+)$",
                                lambda m: m[1] == "3.5", 10, "MAVProxy sees gcs.client's parameter", 0.5)
        assert await drone.param.get_param_float("MIS_TAKEOFF_ALT") == 3.5

        # MAVSDK uploads a mission: gcs.client downloads it, MAVProxy counts it
        items = make_mission(11, 5)
        await drone.mission_raw.upload_mission([RawItem(i.seq, i.frame, i.command, i.current, i.autocontinue,
                                                        i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z,
                                                        i.mission_type) for i in items])
        # (MAVProxy's `wp list` takes any MISSION_ITEM_INT, even one addressed to another station, and the
        # vehicle forwards its answers to every link: so MAVProxy lists while no one else downloads)
        await asyncio.to_thread(mp.command, "wp list", r"Requesting 5 waypoints", 5, "MAVProxy sees 5 items")
        await asyncio.to_thread(mp.expect, r"Saved 5 waypoints", 10, "MAVProxy's download of MAVSDK's mission")
        assert same_items(await v.download_mission(), items) == ""

        # MAVProxy arms: gcs.client and MAVSDK see it; gcs.client disarms: MAVSDK and MAVProxy see it
        await asyncio.to_thread(mp.command, "arm throttle", r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED",
                                5, "MAVProxy's arm")
        await until(lambda: v.state.armed, 5, "gcs.client sees armed")
        await first(drone.telemetry.armed(), lambda a: a, 5)
        await v.disarm()
        await first(drone.telemetry.armed(), lambda a: not a, 5)
        await asyncio.to_thread(mp.expect, r"^" + PROMPT + r"DISARMED$", 5, "MAVProxy sees disarmed")

        # MAVSDK arms and disarms: both others see it
        await drone.action.arm()
        await until(lambda: v.state.armed, 5, "gcs.client sees MAVSDK's arm")
        await drone.action.disarm()
        await until(lambda: not v.state.armed, 5, "gcs.client sees MAVSDK's disarm")
        health = v.link
        assert health.loss_fraction < 0.01, health
    finally:
        await v.close()
        drone._stop_mavsdk_server()
