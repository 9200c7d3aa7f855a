"""``gcs tui --forward``: MAVSDK-Python (gRPC API) flies the real ``sim-vehicle`` THROUGH our forward while the TUI
(Textual pilot) watches, and nothing drops on the way.

Vehicle --udpout--> TUI (udpin) --forward udpout--> MAVSDK (udpin), and MAVSDK's answers back the same way. A
second forward output goes to a plain UDP socket of this test (a tap) so that what the forward relays is counted
frame by frame: every frame the TUI's client accepted reaches the tap, and the vehicle's sequence numbers on the
tap have no gap the client did not see too. Every wait is bounded; the vehicle is stopped by its fixture.
"""

from __future__ import annotations

import asyncio
import socket
import time
from collections.abc import Callable

import pytest
from textual.pilot import Pilot
from textual.widgets import Log, Static

from gcs.tui import GcsApp
from gcs.tui.flight import FlightScreen
from link.codec import Codec
from tests.interop.aio import first
from tests.interop.conftest import free_port

mavsdk_grpc = pytest.importorskip("mavsdk_grpc")
from mavsdk_grpc import System  # noqa: E402


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await pilot.pause(0.1)


class Tap:
    """A UDP socket the forward sends to; decodes and counts what arrives (read without blocking)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
        self.port = self.sock.getsockname()[1]
        self.codec = Codec(sysid=254, compid=190)
        self.frames = 0
        self.raw_equal = True
        self.gaps = 0
        self._last_seq: dict[tuple[int, int], int] = {}

    def drain(self) -> None:
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                return
            for f in self.codec.decode_datagram(data):
                self.frames += 1
                key = (f.src_system, f.src_component)
                last = self._last_seq.get(key)
                if last is not None and f.seq != (last + 1) % 256:
                    self.gaps += (f.seq - last - 1) % 256
                self._last_seq[key] = f.seq


def _status(app: GcsApp) -> str:
    return str(app.screen.query_one("#status", Static).render())


@pytest.mark.timeout(200)
def test_mavsdk_flies_through_the_tuis_forward_while_the_tui_watches(vehicle_process) -> None:  # noqa: ANN001
    vp = vehicle_process()
    mavsdk_port, grpc_port = free_port(), free_port(kind=socket.SOCK_STREAM)
    tap = Tap()
    app = GcsApp(url=f"udpin://127.0.0.1:{vp.port}",
                 forward=(f"udpout://127.0.0.1:{mavsdk_port}", f"udpout://127.0.0.1:{tap.port}"))
    seen: dict[str, object] = {}

    async def main() -> None:
        drone = System(port=grpc_port)
        async with app.run_test(size=(80, 24)) as pilot:
            screen = app.screen
            assert isinstance(screen, FlightScreen)
            await _until(pilot, lambda: screen.vehicle is not None and "Mode AUTO.LOITER" in _status(app), 30,
                         "the TUI connected")
            v = screen.vehicle
            assert v is not None
            events = screen.query_one("#events", Log)
            assert any(f"forwarding to udpout://127.0.0.1:{mavsdk_port}" in line for line in events.lines)

            # mavsdk_server answers only once it has discovered a system: through our forward
            await asyncio.wait_for(drone.connect(system_address=f"udpin://127.0.0.1:{mavsdk_port}"), 60)
            await first(drone.core.connection_state(), lambda s: s.is_connected, 30)
            await first(drone.telemetry.health(), lambda h: h.is_armable and h.is_home_position_ok, 30)
            await asyncio.wait_for(drone.action.arm(), 15)
            await _until(pilot, lambda: "ARMED" in _status(app), 15, "the TUI shows ARMED")
            await asyncio.wait_for(drone.action.takeoff(), 15)
            pos = await first(drone.telemetry.position(), lambda p: p.relative_altitude_m > 2.2, 40)
            seen["mavsdk_alt_m"] = pos.relative_altitude_m
            await _until(pilot, lambda: "IN_AIR" in _status(app) and (v.state.position_enu or (0, 0, 0))[2] > 2.0,
                         15, "the TUI shows the vehicle in the air")
            seen["tui_status_in_air"] = _status(app)
            await asyncio.wait_for(drone.action.land(), 15)
            await first(drone.telemetry.in_air(), lambda a: not a, 60)
            await first(drone.telemetry.armed(), lambda a: not a, 30)
            await _until(pilot, lambda: "ARMED" not in _status(app) and "ON_GROUND" in _status(app), 20,
                         "the TUI shows landed and disarmed")
            tv = screen.vehicle
            assert tv is not None
            seen["vehicle"] = tv.vehicle  # its counters outlive the connection
            seen["link_lost_frames"] = tv.link.lost_frames
            seen["tui_events"] = list(events.lines)
            await pilot.press("ctrl+q")
        del drone  # its mavsdk_server is stopped when the System goes

    asyncio.run(asyncio.wait_for(main(), 190))
    time.sleep(0.3)  # the app closed the link: the last datagrams are in the tap's buffer
    tap.drain()
    veh = seen["vehicle"]
    to_mavsdk, to_tap = veh.forwarding  # type: ignore[attr-defined]
    frames_in = veh._codec.stats.frames_in  # type: ignore[attr-defined]
    print("forward counters:", to_mavsdk, to_tap, "tap frames", tap.frames, "tap gaps", tap.gaps,
          "client lost", seen["link_lost_frames"])
    # MAVSDK's traffic reached the vehicle through us, and nothing of it was dropped as garbage
    assert to_mavsdk.from_peer_frames >= 5 and to_mavsdk.from_peer_dropped == 0  # heartbeats, arm, takeoff, land
    assert to_mavsdk.same_identity == 0  # MAVSDK is 245/190, not our 255/190
    # every frame the client accepted went to each output; the tap got each of them, with no gap of its own
    assert to_mavsdk.to_peer_frames == to_tap.to_peer_frames
    assert to_tap.to_peer_frames == frames_in > 1000
    assert tap.frames == to_tap.to_peer_frames, (tap.frames, to_tap.to_peer_frames)
    assert tap.gaps <= seen["link_lost_frames"]  # type: ignore[operator]
    assert to_tap.send_errors == 0
    # our own transactions were not confused by MAVSDK's answers (none of ours ran); the TUI saw the flight
    assert "IN_AIR" in str(seen["tui_status_in_air"]) and seen["mavsdk_alt_m"] > 2.2  # type: ignore[operator]
    assert not any("Traceback" in line for line in seen["tui_events"])  # type: ignore[union-attr]
