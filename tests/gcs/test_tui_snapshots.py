"""What the TUI shows, as SVG snapshots at 80×24 and 120×40 (pytest-textual-snapshot), with a fake link
(a fixed vehicle state, no network) and a fake clock (the track and hover models filled with fixed vehicle
times, so every frame is the same). Update after a deliberate change with ``pytest --snapshot-update``
and look at the SVGs in ``__snapshots__/``.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator

import pytest
from textual.pilot import Pilot
from textual.widgets import Input, Log

from gcs.client import LinkHealth, State
from gcs.client.state import Geodetic, Home, MissionProgress, wind_from_ned
from gcs.tui import GcsApp
from gcs.tui.flight import FlightScreen
from gcs.tui.models import Waypoint


class FakeVehicle:
    """What the screens read of ``gcs.client.Vehicle``: a fixed state and link, no messages."""

    sysid = 1
    wind_component = 1  # it streams WIND_COV: the gust form opens

    def __init__(self) -> None:
        self.recorder = None
        self.state = State(mode="AUTO.LOITER", armed=True, landed_state="IN_AIR",
                           position_ned=(1.02, 0.97, -1.01), position_enu=(0.97, 1.02, 1.01),
                           velocity_ned=(0.05, -0.02, 0.0), attitude_deg=(6.2, -5.8, 90.0),
                           battery_fraction=0.91, law=2, time_boot_ms=61_250,
                           geodetic=Geodetic(37.0, 127.0, 51.01, 1.01), home=Home(37.0, 127.0, 50.0),
                           wind=wind_from_ned(2.83, 2.83, 0.0), mission=MissionProgress(1, 3, "ACTIVE"))
        self.link = LinkHealth(received_frames=30_000, lost_frames=0, loss_fraction=0.0,
                               message_rates_hz={}, bytes_per_s=21_000.0, since_heartbeat_s=0.4, rtt_s=0.002,
                               lost=False)

    async def messages(self, name: str) -> AsyncIterator[object]:
        await asyncio.Event().wait()  # nothing ever arrives: the models keep what the test put in
        yield None

    def set_objective(self, e_m: float, n_m: float, u_m: float) -> None:
        pass


def _app() -> GcsApp:
    return GcsApp(vehicle=FakeVehicle())  # type: ignore[arg-type]


async def _fill(pilot: Pilot[None]) -> None:
    """20 s of a circle around the objective, a gust from t = 45 s, a 3-waypoint plan."""
    screen = pilot.app.screen
    assert isinstance(screen, FlightScreen)
    s = screen.session
    s.plan.waypoints = [Waypoint(0.0, 0.0, 2.5), Waypoint(2.0, 0.0, 2.5), Waypoint(2.0, 2.0, 2.5, 5.0)]
    for i in range(1000):
        t = 41.25 + i * 0.02
        r = 0.3 * math.exp(-i / 400)
        e, n = 1.0 + r * math.cos(i / 40), 1.0 + r * math.sin(i / 40)
        s.track.add(t, e, n)
        s.hover.add_position(t, e, n, 1.0 + 0.02 * math.sin(i / 25))
        if i % 5 == 0:
            s.hover.add_wind(t, 4.0 if t >= 45.0 else 0.0)
        if i % 25 == 0:
            s.hover.update()
    await pilot.pause(0.5)  # the 10 Hz and 5 Hz timers draw it


@pytest.mark.parametrize("size", [(80, 24), (120, 40)])
def test_flight_screen(snap_compare: object, size: tuple[int, int]) -> None:
    assert snap_compare(_app(), terminal_size=size, run_before=_fill)  # type: ignore[operator]


def test_mission_screen(snap_compare: object) -> None:
    async def open_mission(pilot: Pilot[None]) -> None:
        await _fill(pilot)
        await pilot.press("m")
        await pilot.pause(0.5)

    assert snap_compare(_app(), terminal_size=(80, 24), run_before=open_mission)  # type: ignore[operator]


def test_gust_form(snap_compare: object) -> None:
    async def open_gust(pilot: Pilot[None]) -> None:
        await _fill(pilot)
        await pilot.press("g")
        await pilot.pause(0.3)
        for field in pilot.app.screen.query(Input):  # a blinking cursor would make the frame depend on timing
            field.cursor_blink = False
        await pilot.pause(0.1)

    assert snap_compare(_app(), terminal_size=(80, 24), run_before=open_gust)  # type: ignore[operator]


def test_event_log_follows_the_newest_line() -> None:
    """Regression: the events log must scroll to each new line (it stopped doing so once)."""

    async def main() -> None:
        app = _app()
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.pause(0.3)
            screen = app.screen
            assert isinstance(screen, FlightScreen)
            for i in range(12):
                screen.event(f"line {i}")
            await pilot.pause(0.3)
            log = screen.query_one("#events", Log)
            assert log.max_scroll_y > 0 and log.scroll_y == log.max_scroll_y

    asyncio.run(main())
