"""A real failsafe of our vehicle, seen on the TUI's flight screen (Textual's pilot, 80×24).

The TUI reaches a real ``sim-vehicle`` through a UDP relay on 127.0.0.1 that can cut the uplink (the TUI's
frames to the vehicle) while the downlink keeps flowing: to the vehicle that is the ground station going silent,
so after ``COM_DL_LOSS_T`` (3 s here) its GCS-loss failsafe holds and says so (STATUSTEXT CRITICAL, HEARTBEAT
``system_status`` CRITICAL). Before the failsafe the ready line says READY to arm on the ground, then ARMED;
at the first redraw after the failsafe's STATUSTEXT is in the state, the event log has it (coloured) and a
notification is up; at the first redraw after the CRITICAL HEARTBEAT, the ready line says FAILSAFE. Uplink
back: "regained", ARMED again. Every wait is bounded; the relay and the vehicle are stopped at the end.
"""

from __future__ import annotations

import asyncio
import contextlib
import select
import socket
import threading
import time
from collections.abc import Callable

import pytest
from textual.pilot import Pilot
from textual.widgets import Log

from gcs.tui import GcsApp
from gcs.tui.alerts import ReadyIndicator
from gcs.tui.flight import FlightScreen
from link.dialect import mav
from tests.interop.conftest import free_port, vehicle_process  # noqa: F401  (fixture)

LOST_TEXT = "GCS connection lost: holding"


class UplinkCut:
    """Relay vehicle <-> TUI on 127.0.0.1; while ``cut`` the TUI's datagrams are dropped."""

    def __init__(self, tui_port: int) -> None:
        self.a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the vehicle sends here
        self.a.bind(("127.0.0.1", 0))
        self.b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # to and from the TUI
        self.b.bind(("127.0.0.1", 0))
        self.port = self.a.getsockname()[1]
        self.tui = ("127.0.0.1", tui_port)
        self.cut = False
        self.dropped = 0
        self._vehicle: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.a, self.b], [], [], 0.05)
            for s in ready:
                with contextlib.suppress(OSError):
                    data, addr = s.recvfrom(65535)
                    if s is self.a:
                        self._vehicle = addr
                        self.b.sendto(data, self.tui)
                    elif self.cut:
                        self.dropped += 1
                    elif self._vehicle is not None:
                        self.a.sendto(data, self._vehicle)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.a.close()
        self.b.close()


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await pilot.pause(0.1)


@pytest.mark.timeout(150)
def test_a_real_gcs_loss_failsafe_is_on_screen_at_the_next_redraw(vehicle_process, tmp_path) -> None:  # noqa: ANN001, F811
    """Live, then replayed: the recording of that flight (``--record``) driven through ``--replay`` shows
    the same failsafe (the red line, the FAILSAFE ready line) and reaches its end."""
    tui_port = free_port()
    record = tmp_path / "failsafe.mcap"
    relay = UplinkCut(tui_port)
    try:
        vehicle_process(port=relay.port)
        app = GcsApp(url=f"udpin://127.0.0.1:{tui_port}", record=record)

        async def main() -> None:
            async with app.run_test(size=(80, 24)) as pilot:
                screen = app.screen
                assert isinstance(screen, FlightScreen)
                ready = screen.query_one("#ready", ReadyIndicator)
                events = screen.query_one("#events", Log)
                await _until(pilot, lambda: screen.vehicle is not None and ready.text == "READY to arm", 30.0,
                             "READY to arm on the ground")
                v = screen.vehicle
                assert v is not None and ready.level == "-ok"
                # 3 s: three of our 1 Hz heartbeats (at 1 s the normal jitter of a 1 Hz heartbeat would trip it)
                await asyncio.wait_for(v.set_param("COM_DL_LOSS_T", 3.0), 10)
                await asyncio.wait_for(v.set_param("COM_DLL_LAND_T", 60.0), 10)  # hold, do not land, here
                await pilot.press("a")
                await _until(pilot, lambda: v.state.armed and ready.text == "ARMED", 15.0, "ARMED shown")
                await pilot.press("t")
                await _until(pilot, lambda: v.state.landed_state == "IN_AIR", 30.0, "in the air")
                assert "[INFO] Armed" in events.lines
                assert not any(st.text == LOST_TEXT for st in v.state.statustext)  # no failsafe before the cut

                relay.cut = True  # the vehicle hears nothing from us from now on
                await _until(pilot, lambda: any(st.text == LOST_TEXT for st in v.state.statustext), 30.0,
                             "the vehicle's failsafe STATUSTEXT")
                screen.refresh_status()  # one redraw (the 10 Hz timer may have drawn it already)
                assert f"[CRIT] {LOST_TEXT}" in events.lines
                await pilot.pause()  # App.notify posts a message: handled on the app's next turn
                notes = [(n.title, n.message, n.severity) for n in app._notifications]
                assert ("Vehicle CRIT", LOST_TEXT, "error") in notes
                await _until(pilot, lambda: v.state.system_status == mav.MAV_STATE_CRITICAL, 10.0,
                             "HEARTBEAT system_status CRITICAL")
                screen.refresh_status()
                assert ready.text == f"FAILSAFE  vehicle CRITICAL: {LOST_TEXT}" and ready.level == "-bad"
                assert v.state.mode == "AUTO.LOITER" and relay.dropped > 0

                relay.cut = False
                await _until(pilot, lambda: "[INFO] GCS connection regained" in events.lines, 20.0, "regained")
                await _until(pilot, lambda: ready.text == "ARMED", 10.0, "ARMED again")
                assert "Traceback" not in "\n".join(events.lines)
                await pilot.press("ctrl+q")
                await pilot.press("ctrl+q")  # flying: twice

        asyncio.run(asyncio.wait_for(main(), 140))
    finally:
        relay.close()

    from gcs.client.replay import ReplaySource

    replay = GcsApp(replay=ReplaySource.load(record), replay_rate=1.0)

    async def again() -> None:
        async with replay.run_test(size=(80, 24)) as pilot:
            screen = replay.screen
            ready = screen.query_one("#ready", ReadyIndicator)
            events = screen.query_one("#events", Log)
            seen: list[tuple[str, str]] = []

            def failsafe_shown() -> bool:  # the recorded failsafe lasts about 1 s: at x1, several redraws
                if ready.text.startswith("FAILSAFE"):
                    seen.append((ready.text, ready.level))
                return bool(seen) and f"[CRIT] {LOST_TEXT}" in events.lines

            await _until(pilot, failsafe_shown, 60.0, "the replayed failsafe: its red line and the FAILSAFE line")
            assert seen[0] == (f"FAILSAFE  vehicle CRITICAL: {LOST_TEXT}", "-bad")
            await _until(pilot, lambda: "END OF RECORDING" in str(screen.query_one("#status").border_title), 60.0,
                         "the end of the recording")
            assert "[INFO] GCS connection regained" in events.lines and "Traceback" not in "\n".join(events.lines)
            await pilot.press("ctrl+q")

    asyncio.run(asyncio.wait_for(again(), 130))
