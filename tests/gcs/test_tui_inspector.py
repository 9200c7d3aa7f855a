"""The inspector screen at 80×24 with an in-memory vehicle (no network): its tables, picking a message and fields,
the plot's labels with units; and the plain functions it formats with."""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path

import numpy as np
import pytest
from textual.containers import Vertical
from textual.pilot import Pilot
from textual.widgets import DataTable, Static

from gcs.client import LinkHealth, State
from gcs.client.inspector import FieldKey, MessageInspector, MessageKey, SeriesView
from gcs.tui import GcsApp
from gcs.tui.flight import FlightScreen
from gcs.tui.inspector import InspectorScreen, plot_points, rate_text, series_label, value_text
from link.dialect import mav


class InspectedVehicle:
    """A vehicle whose inspector is fed by a task at 50 Hz (ATTITUDE) and 1 Hz (HEARTBEAT) on a fake clock."""

    sysid = 1
    wind_component = 1

    def __init__(self) -> None:
        self.recorder = None
        self.t_s = 0.0
        self.inspector = MessageInspector(clock=lambda: self.t_s)
        self.inspector.vehicle_sysid = 1
        self.state = State(mode="AUTO.LOITER", time_boot_ms=0)
        self.link = LinkHealth(received_frames=0, lost_frames=0, loss_fraction=0.0, message_rates_hz={},
                               bytes_per_s=0.0, since_heartbeat_s=0.1, rtt_s=None, lost=False)

    def tick(self, n: int) -> None:
        for _ in range(n):
            self.t_s += 0.02
            k = round(self.t_s / 0.02)
            self.inspector.feed(1, 1, mav.MAVLink_attitude_message(k * 20, math.sin(self.t_s), 0.0, 0.0, 0, 0, 0),
                                self.t_s)
            self.inspector.feed(1, 25, mav.MAVLink_attitude_quaternion_message(
                k * 20, 1, 0, 0, 0, 0.5, 0, 0, [0.0, 0.0, self.t_s, 0.0]), self.t_s)
            if k % 50 == 0:
                self.inspector.feed(1, 1, mav.MAVLink_heartbeat_message(2, 12, 0x81, 4 << 16 | 3 << 24, 4, 3),
                                    self.t_s)
        self.state = State(mode="AUTO.LOITER", time_boot_ms=round(self.t_s * 1000))

    async def messages(self, name: str) -> AsyncIterator[object]:
        await asyncio.Event().wait()
        yield None

    def set_objective(self, e_m: float, n_m: float, u_m: float) -> None:
        pass


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await pilot.pause(0.05)


def _cells(table: DataTable[object]) -> list[list[str]]:
    return [[str(c) for c in table.get_row_at(i)] for i in range(table.row_count)]


def test_inspector_screen_lists_picks_and_plots_at_80x24(tmp_path: Path) -> None:
    v = InspectedVehicle()
    v.tick(500)  # 10 s
    app = GcsApp(vehicle=v)  # type: ignore[arg-type]

    async def main() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            flight = app.screen
            assert isinstance(flight, FlightScreen)
            await _until(pilot, lambda: flight.vehicle is not None, 5.0, "the vehicle")
            await pilot.press("i")
            await _until(pilot, lambda: isinstance(app.screen, InspectorScreen), 5.0, "inspector")
            screen = app.screen
            messages = screen.query_one("#messages", DataTable)
            await _until(pilot, lambda: messages.row_count == 3, 5.0, "three message rows")
            rows = _cells(messages)
            assert [r[:2] for r in rows] == [["1:1", "ATTITUDE"], ["1:1", "HEARTBEAT"], ["1:25", "ATTITUDE_QUATERNION"]]
            assert float(rows[0][2]) == 50.0 and rows[0][3] == "500" and rows[0][4].startswith("roll=")
            assert float(rows[1][2]) == 1.0
            await pilot.press("enter")  # ATTITUDE's fields
            fields = screen.query_one("#fields", DataTable)
            await _until(pilot, lambda: fields.row_count == 7, 5.0, "ATTITUDE's fields")
            assert [r[0] for r in _cells(fields)][:3] == [" time_boot_ms", " roll", " pitch"]
            assert _cells(fields)[1][2] == "rad" and app.focused is fields
            await pilot.press("down", "space")  # roll
            await _until(pilot, lambda: screen.snap is not None and len(screen.snap.series) == 1, 5.0, "roll plotted")
            await _until(pilot, lambda: _cells(fields)[1][0] == "●roll", 5.0, "roll marked")
            # the quaternion's offset array element, from the other component: a second unit-less series
            await pilot.press("shift+tab")
            await _until(pilot, lambda: app.focused is messages, 5.0, "messages focused")
            await pilot.press("down", "down", "enter")
            await _until(pilot, lambda: " repr_offset_q[2]" in [r[0] for r in _cells(fields)], 5.0, "quaternion fields")
            row = [r[0] for r in _cells(fields)].index(" repr_offset_q[2]")
            fields.move_cursor(row=row)
            await pilot.press("enter")
            v.tick(100)
            await _until(pilot, lambda: screen.snap is not None and len(screen.snap.series) == 2
                         and all(s.t_s.size for s in screen.snap.series), 5.0, "two series")
            labels = sorted(series_label(s) for s in screen.snap.series)
            assert labels == ["1:1 ATTITUDE.roll rad", "1:25 ATTITUDE_QUATERNION.repr_offset_q[2]"]
            roll = next(s for s in screen.snap.series if s.key.field == "roll")
            assert roll.t_s.size == 100 and roll.values[-1] == pytest.approx(math.sin(v.t_s))
            await pilot.pause(0.5)
            box = screen.query_one("#plotbox", Vertical)
            assert box.border_title == "Plot 30 s"
            legend = str(screen.query_one("#legend", Static).render())
            assert "━ 1:1 ATTITUDE.roll rad" in legend
            assert "━ 1:25 ATTITUDE_QUATERNION.repr_offset_q[2] (right)" in legend
            await pilot.press("w")
            assert box.border_title == "Plot 60 s"
            info = str(screen.query_one("#info", Static).render())
            assert "3 messages from 2 components" in info and "2/8 plotted" in info
            app.save_screenshot(str(tmp_path / "inspector.svg"))
            await pilot.press("x")
            await _until(pilot, lambda: screen.snap is not None and not screen.snap.series, 5.0, "cleared")
            await pilot.press("escape")
            await _until(pilot, lambda: app.screen is flight, 5.0, "back to flight")

    asyncio.run(main())


def test_formatting() -> None:
    assert rate_text(49.96) == "50.0" and rate_text(1234.0) == "1234" and rate_text(math.inf) == "∞"
    assert value_text(3.0) == "3" and value_text(0.1234567) == "0.123457" and value_text(math.nan) == "NaN"
    assert value_text(4.0, "ACTIVE") == "4 ACTIVE"
    key = FieldKey(MessageKey(1, 1, "ATTITUDE"), "roll")
    s = SeriesView(key, "rad", np.linspace(-10, 0, 1001), np.r_[np.arange(1000.0), np.nan])
    t, val = plot_points(s, 100)
    assert len(t) <= 100 and t[-1] == pytest.approx(-0.01) and not any(math.isnan(x) for x in val)
