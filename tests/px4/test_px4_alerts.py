"""Alerts and readiness on real PX4 SIH (airframe 10040, ``make test-px4``; skipped without a PX4 build, see
conftest.py), with Textual's pilot at 80×24.

PX4 v1.18 reports its pre-arm state in SYS_STATUS's health alone (MAV_SYS_STATUS_PREARM_CHECK, never in
present/enabled). A real pre-arm failure is made with a stock parameter: ``COM_CPU_MAX`` 1 % (SITL's CPU load is
far above it). The ready line goes from READY to NOT READY with PX4's own reason; ``a`` is refused and PX4's
``Preflight Fail: CPU load too high: …`` (CRITICAL) is red in the event log and pops up a notification;
``COM_CPU_MAX`` back to its default: READY again. The parameter is put back before the test ends.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

import pytest
from textual.pilot import Pilot
from textual.widgets import Log

from gcs.tui import GcsApp
from gcs.tui.alerts import ReadyIndicator
from gcs.tui.flight import FlightScreen
from tests.px4.conftest import GCS_PORT, Px4Sih

CPU_FAIL = "Preflight Fail: CPU load too high"


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str,
                 extra: Callable[[], object] = lambda: "") -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what} ({extra()})")
        await pilot.pause(0.1)


@pytest.mark.timeout(300)
def test_px4_prearm_failure_on_the_ready_line_and_in_red(px4_sih: Px4Sih) -> None:
    app = GcsApp(url=f"udpin://127.0.0.1:{GCS_PORT}")

    async def main() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            flight = app.screen
            assert isinstance(flight, FlightScreen)
            ready = flight.query_one("#ready", ReadyIndicator)
            events = flight.query_one("#events", Log)
            await _until(pilot, lambda: flight.vehicle is not None and ready.text == "READY to arm", 120.0,
                         "PX4 ready to arm", lambda: ready.text)
            v = flight.vehicle
            assert v is not None and ready.level == "-ok"
            default = await asyncio.wait_for(v.get_param("COM_CPU_MAX"), 15)
            try:
                await asyncio.wait_for(v.set_param("COM_CPU_MAX", 1.0), 15)
                await _until(pilot, lambda: ready.text.startswith("NOT READY  pre-arm checks fail"), 30.0,
                             "NOT READY", lambda: ready.text)
                assert ready.level == "-bad"
                await pilot.press("a")
                await _until(pilot, lambda: any(line.startswith(f"[CRIT] {CPU_FAIL}") for line in events.lines),
                             20.0, "PX4's Preflight Fail in the event log", lambda: events.lines[-5:])
                await pilot.pause()
                assert any(n.title == "Vehicle CRIT" and n.message.startswith(CPU_FAIL) for n in app._notifications)
                assert any(line.startswith("arm: ") and "accepted" not in line for line in events.lines)
                flight.refresh_status()
                assert f"last: {CPU_FAIL}" in ready.text and not v.state.armed
            finally:
                await asyncio.wait_for(v.set_param("COM_CPU_MAX", default), 15)
            await _until(pilot, lambda: ready.text == "READY to arm", 30.0, "READY again", lambda: ready.text)
            await pilot.press("ctrl+q")

    asyncio.run(asyncio.wait_for(main(), 280))
