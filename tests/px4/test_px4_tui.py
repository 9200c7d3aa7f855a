"""The ground-station TUI on real PX4 SIH (airframe 10040, stock parameters; ``make test-px4``, skipped without
a PX4 build, see conftest.py), driven with Textual's pilot as a person would with the keys:

PX4's whole parameter set listed on the params screen (every index of its declared count; none of our names),
the PX4 modes it flies in the status panel (AUTO.LOITER, AUTO.MISSION, AUTO.LAND) and its STATUSTEXT in the
event log, ``c`` and ``g`` answered with "not available on this vehicle", and a 3-waypoint mission edited in
the mission screen, uploaded, read back (the same 3 waypoints), started and flown to its end.
"""

from __future__ import annotations

import asyncio
import math
import re
import time
from collections.abc import Callable

import pytest
from textual.pilot import Pilot
from textual.widgets import DataTable, Input, Log, Static

from gcs.tui import GcsApp
from gcs.tui.flight import NO_GUST, NO_LAW, FlightScreen
from gcs.tui.forms import FormScreen
from gcs.tui.mission import MissionScreen
from gcs.tui.params import ParamsScreen
from tests.px4.conftest import GCS_PORT, Px4Sih

#: ENU m from home, height above home: the mission typed into the form.
WAYPOINTS = [(0.0, 3.0, 3.0), (3.0, 3.0, 3.0), (3.0, 0.0, 3.0)]


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            flight = next(s for s in pilot.app.screen_stack if isinstance(s, FlightScreen))
            raise AssertionError(f"timed out waiting for {what}; the event log ends: {_lines(flight, '#events')[-8:]}")
        await pilot.pause(0.1)


def _lines(screen: object, selector: str) -> list[str]:
    return list(screen.query_one(selector, Log).lines)  # type: ignore[attr-defined]


@pytest.mark.timeout(400)
def test_the_tui_on_px4_sih(px4_sih: Px4Sih) -> None:
    app = GcsApp(url=f"udpin://127.0.0.1:{GCS_PORT}")
    seen: dict[str, object] = {}

    async def main() -> None:
        async with app.run_test(size=(100, 30)) as pilot:
            flight = app.screen
            assert isinstance(flight, FlightScreen)
            status = lambda: str(flight.query_one("#status", Static).render())  # noqa: E731
            events = lambda: _lines(flight, "#events")  # noqa: E731
            await _until(pilot, lambda: flight.vehicle is not None and flight.vehicle.state.home is not None,
                         90.0, "PX4 connected, its home known")
            v = flight.vehicle
            assert v is not None and v.sysid == px4_sih.sysid
            await _until(pilot, lambda: "Mode AUTO.LOITER" in status(), 10.0, "PX4's boot mode shown")

            # c asks PX4 for CTL_LAW; PX4 answers PARAM_ERROR DOES_NOT_EXIST (with a garbage param_index, which
            # the client once took for "no answer")
            await pilot.press("c")
            await _until(pilot, lambda: NO_LAW in events(), 15.0, "law switch not available")
            await pilot.press("g")
            await _until(pilot, lambda: NO_GUST in events(), 5.0, "gust not available")
            assert not isinstance(app.screen, FormScreen)

            # the whole parameter set
            await pilot.press("p")
            await _until(pilot, lambda: isinstance(app.screen, ParamsScreen), 5.0, "params screen")
            params = app.screen
            message = lambda: str(params.query_one("#message", Static).render())  # noqa: E731
            shown: set[str] = set()

            def done() -> bool:
                shown.add(message())
                return re.fullmatch(r"\d+ parameters, downloaded in \d+\.\d s", message()) is not None

            await _until(pilot, done, 60.0, "PX4's parameter list")
            seen["params_message"] = message()
            table = params.query_one("#params", DataTable)
            n = int(message().split()[0])
            assert table.row_count == n == len(params.values) > 900  # PX4 v1.18 SIH: about 950
            assert {"MIS_TAKEOFF_ALT", "MPC_XY_VEL_MAX", "SIH_MASS"} <= set(params.values)
            assert "CTL_LAW" not in params.values
            progress = [m for m in shown if m.startswith("loading parameters… ")]
            for line in progress:  # "loading parameters… k / n" (or "? " before PX4's first answer)
                got, total = re.fullmatch(r"loading parameters… (\d+) / (\d+|\?)", line).groups()  # type: ignore[union-attr]
                assert total in ("?", str(n)) and int(got) <= n
            params.query_one("#search", Input).value = "mis_takeoff"
            await _until(pilot, lambda: table.row_count == 1, 5.0, "search")
            assert str(table.get_row_at(0)[0]) == "MIS_TAKEOFF_ALT"
            await pilot.press("escape")
            await _until(pilot, lambda: app.screen is flight, 5.0, "back to flight")

            # a 3-waypoint mission: typed in, uploaded, the plan emptied, read back from PX4
            await pilot.press("m")
            await _until(pilot, lambda: isinstance(app.screen, MissionScreen), 5.0, "mission screen")
            mission = app.screen
            for e, n_m, u in WAYPOINTS:
                await pilot.press("n")
                await _until(pilot, lambda: isinstance(app.screen, FormScreen), 5.0, "waypoint form")
                form = app.screen
                for key, value in (("e", e), ("n", n_m), ("u", u)):
                    form.query_one(f"#field-{key}", Input).value = f"{value:g}"
                form.query_one("#field-e", Input).focus()
                await pilot.press("enter")
                await _until(pilot, lambda: app.screen is mission, 5.0, "form closed")
            await pilot.press("u")
            await _until(pilot, lambda: "upload: done — 3 items" in _lines(mission, "#messages"), 20.0, "upload")
            flight.session.plan.waypoints = []
            mission.redraw()
            await pilot.press("f")
            await _until(pilot, lambda: "download: done — 3 items" in _lines(mission, "#messages"), 20.0,
                         "download")
            got = [(w.e_m, w.n_m, w.u_m) for w in flight.session.plan.waypoints]
            assert len(got) == 3 and mission.query_one("#waypoints", DataTable).row_count == 3
            for a, b in zip(got, WAYPOINTS, strict=True):
                assert math.dist(a, b) < 0.02, (got, WAYPOINTS)  # degE7 on the wire: about 1 cm
            await pilot.press("escape")

            # arm (PX4 refuses until its estimator is ready: ask again), start the mission at once
            deadline = time.monotonic() + 90.0
            while not v.state.armed:
                assert time.monotonic() < deadline, events()[-10:]
                before = len(events())
                await pilot.press("a")
                await _until(pilot, lambda before=before: any(line.startswith("arm: ") for line in events()[before:]),
                             15.0, "arm answered")
                if not any(line == "arm: accepted" for line in events()[before:]):
                    await pilot.pause(3.0)
                await pilot.pause(0.5)
            await pilot.press("m")
            await _until(pilot, lambda: isinstance(app.screen, MissionScreen), 5.0, "mission screen")
            mission = app.screen
            assert len(flight.session.plan.waypoints) == 3  # the plan lives in the session, across screens
            await pilot.press("S")
            await _until(pilot, lambda: "start mission: done" in _lines(mission, "#messages"), 10.0, "start")
            progress_line = lambda: str(mission.query_one("#progress", Static).render())  # noqa: E731
            await _until(pilot, lambda: "mode AUTO.MISSION" in progress_line(), 10.0, "AUTO.MISSION shown")
            await _until(pilot, lambda: "item 3/3 COMPLETE" in progress_line(), 120.0, "mission flown")
            assert v.state.position_enu is not None
            seen["end_enu"] = v.state.position_enu
            await pilot.press("escape")
            await _until(pilot, lambda: app.screen is flight, 5.0, "back to flight")
            await pilot.press("l")
            await _until(pilot, lambda: "Mode AUTO.LAND" in status(), 15.0, "AUTO.LAND shown")
            await _until(pilot, lambda: not v.state.armed, 90.0, "landed and disarmed")
            seen["events"] = events()
            await pilot.press("ctrl+q")

    asyncio.run(main())
    print(f"PX4 SIH params screen: {seen['params_message']}")  # shown with pytest -s
    lines = seen["events"]
    assert isinstance(lines, list)
    assert "[INFO] Armed by external command" in lines and "[INFO] Mission finished, loitering" in lines, lines
    assert not any("\\x09" in line or "Traceback" in line for line in lines), lines
    end = seen["end_enu"]
    assert isinstance(end, tuple) and math.dist(end[:2], WAYPOINTS[-1][:2]) < 1.5, end
