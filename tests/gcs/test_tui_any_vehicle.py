"""The TUI on a vehicle that is not ours (in-process, no sockets): a PX4-like autopilot with 1200 parameters
and none of ours (no ``CTL_LAW``), no WIND_COV, PX4 modes and PX4's STATUSTEXT.

The vehicle side is ``tests/gcs/test_client_services.py``'s scripted autopilot over the in-memory transport,
with ``link.params.ParamServer`` answering the parameter protocol; the test releases the list in two parts,
so the progress line is seen half way (``500 / 1200``) whatever the machine's speed. Every wait is bounded.
"""

from __future__ import annotations

import asyncio
import re
import time
from collections.abc import Callable

from textual.pilot import Pilot
from textual.widgets import DataTable, Log, Static

from gcs.tui import GcsApp
from gcs.tui.flight import NO_GUST, NO_LAW, FlightScreen
from gcs.tui.forms import FormScreen
from gcs.tui.params import ParamsScreen
from link.dialect import mav
from link.heartbeat import heartbeat_message, px4_custom_mode
from link.params import ParamServer, ParamSpec
from link.params.values import INT32, REAL32
from tests.gcs.test_client_services import Autopilot, connected

N_PARAMS = 1200
HALF = 500


def _specs() -> list[ParamSpec]:
    """1200 PX4-style names (``GRP12_P034``), floats and integers; none of them ours."""
    return [ParamSpec(f"GRP{i // 40:02d}_P{i % 40:03d}", float(i % 7), INT32 if i % 3 == 0 else REAL32)
            for i in range(N_PARAMS)]


class ParamVehicle:
    """Answers the client's parameter traffic with a ParamServer; list entries go out only up to ``allow``."""

    def __init__(self, ap: Autopilot) -> None:
        self.ap = ap
        self.server = ParamServer(_specs(), sysid=1, compid=1)
        self.allow = HALF
        self.sent_list = 0
        self.names_seen: list[str] = []  # names of the client's PARAM_REQUEST_READs

    async def run(self) -> None:
        while True:
            for f in self.ap.sent_frames():
                if f.name == "PARAM_REQUEST_LIST":
                    self.sent_list = 0
                if f.name == "PARAM_REQUEST_READ":
                    self.names_seen.append(f.msg.param_id.rstrip("\x00") if isinstance(f.msg.param_id, str)
                                           else f.msg.param_id.decode().rstrip("\x00"))
                for m in self.server.handle(f, 0.0).messages:
                    self.ap.say(m)
            if self.sent_list < self.allow:
                for m in self.server.poll(0.0).messages:
                    self.ap.say(m)
                    self.sent_list += 1
            await asyncio.sleep(0.002)


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await pilot.pause(0.05)


def _events(screen: FlightScreen) -> list[str]:
    return list(screen.query_one("#events", Log).lines)


def test_px4_like_vehicle_params_progress_modes_and_no_law_or_gust() -> None:
    async def main() -> None:
        v, ap, _ = await connected(wind_compid=None)  # nothing streams WIND_COV (PX4 SIH)
        pv = ParamVehicle(ap)
        pump = asyncio.create_task(pv.run())
        try:
            app = GcsApp(vehicle=v)
            async with app.run_test(size=(80, 24)) as pilot:
                flight = app.screen
                assert isinstance(flight, FlightScreen)
                ap.say(heartbeat_message(mav_type=mav.MAV_TYPE_QUADROTOR, autopilot=mav.MAV_AUTOPILOT_PX4,
                                         base_mode=mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                         custom_mode=px4_custom_mode(3, 1), system_status=mav.MAV_STATE_ACTIVE))
                ap.say(mav.MAVLink_statustext_message(mav.MAV_SEVERITY_INFO, b"Armed by external command\t"))
                status = lambda: str(flight.query_one("#status", Static).render())  # noqa: E731
                await _until(pilot, lambda: "Mode POSCTL.ORBIT" in status(), 5.0, "the PX4 mode shown")
                await _until(pilot, lambda: "[INFO] Armed by external command" in _events(flight), 5.0,
                             "STATUSTEXT shown without PX4's trailing tab")

                # c: the vehicle is asked for CTL_LAW once, says it does not exist; no error, no set
                await pilot.press("c")
                await _until(pilot, lambda: NO_LAW in _events(flight), 5.0, "law not available")
                assert pv.names_seen == ["CTL_LAW"]
                await pilot.press("c")  # known now: not asked again
                await _until(pilot, lambda: _events(flight).count(NO_LAW) == 2, 5.0, "second answer")
                assert pv.names_seen == ["CTL_LAW"]
                assert not any("Error" in line or "Traceback" in line for line in _events(flight))

                # g: no gust form on a vehicle that takes no gust
                await pilot.press("g")
                await _until(pilot, lambda: NO_GUST in _events(flight), 5.0, "gust not available")
                assert not isinstance(app.screen, FormScreen)

                # p: the whole list, with its progress half way
                await pilot.press("p")
                await _until(pilot, lambda: isinstance(app.screen, ParamsScreen), 5.0, "params screen")
                params = app.screen
                message = lambda: str(params.query_one("#message", Static).render())  # noqa: E731
                await _until(pilot, lambda: message() == f"loading parameters… {HALF} / {N_PARAMS}", 10.0,
                             "progress half way")
                table = params.query_one("#params", DataTable)
                assert table.row_count == 0
                pv.allow = N_PARAMS
                await _until(pilot, lambda: re.fullmatch(rf"{N_PARAMS} parameters, downloaded in \d+\.\d s",
                                                         message()) is not None, 20.0, "the whole list")
                assert table.row_count == N_PARAMS
                assert sorted(str(table.get_row_at(i)[0]) for i in range(N_PARAMS)) == sorted(pv.server.names)
                row = table.get_row_at(3)  # GRP00_P003: index 3, an INT32 holding 3 % 7
                assert [str(c) for c in row] == ["GRP00_P003", "3", "INT32", "1", "", "", ""]  # no metadata
                assert flight.session.law_available is False
                await pilot.press("escape")
                await pilot.press("ctrl+q")
        finally:
            pump.cancel()
            await v.close()

    asyncio.run(main())
