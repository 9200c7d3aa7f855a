"""The Textual ground station against a real ``sim-vehicle`` subprocess (started by the app, ``--speed 4``).

Every wait is bounded by a deadline; each test runs its own event loop with ``asyncio.run``.
"""

from __future__ import annotations

import asyncio
import math
import re
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from textual.pilot import Pilot
from textual.widgets import DataTable, Input, Log, Static

from gcs.cli import main as gcs_main
from gcs.client import LinkHealth, State
from gcs.client.state import Geodetic
from gcs.recorder import read_topics
from gcs.tui import GcsApp
from gcs.tui.flight import FlightScreen
from gcs.tui.forms import FormScreen
from gcs.tui.mission import MissionScreen
from gcs.tui.params import ParamsScreen
from gcs.tui.status import next_law, status_lines
from gcs.tui.track import TrackPlot
from tests.cli_main import call_main

GCS = Path(sys.executable).parent / "gcs"


def _link(**kw: object) -> LinkHealth:
    base: dict[str, object] = {"received_frames": 0, "lost_frames": 0, "loss_fraction": 0.0,
                               "message_rates_hz": {}, "bytes_per_s": 0.0, "since_heartbeat_s": None,
                               "rtt_s": None, "lost": False}
    base.update(kw)
    return LinkHealth(**base)  # type: ignore[arg-type]


def test_law_cycle() -> None:
    assert [next_law(v) for v in (0, 1, 2, 3, None, 99)] == ["tsta", "astrl", "pid", "csmc", "csmc", "csmc"]


def test_status_lines_fit_and_show_altitude() -> None:
    s = State(mode="AUTO.LOITER", armed=True, landed_state="IN_AIR", position_enu=(1.234, -2.0, 2.46),
              velocity_ned=(0.1, 0.2, -0.3), attitude_deg=(1.0, -2.0, 359.0), battery_fraction=0.87,
              law=2, time_boot_ms=12345, geodetic=Geodetic(37.0, 127.0, 62.46, 2.46))
    lines = status_lines(s, _link(loss_fraction=0.125, lost=True, since_heartbeat_s=4.0))
    text = "\n".join(lines)
    assert all(len(line) <= 78 for line in lines)
    assert "Alt 2.5 m" in text and "ARMED" in text and "IN_AIR" in text and "Law astrl" in text
    assert "t 12.3 s" in text and "Battery 87 %" in text and "LOST" in text and "loss 12.5 %" in text
    assert "Alt -- m" in "\n".join(status_lines(State(), _link()))
    # lost frames, bursts and the longest silence are shown, and a huge count still fits
    bursty = status_lines(s, _link(lost_frames=123_456, bursts=4321, loss_fraction=0.125, longest_silence_s=13.2,
                                   since_heartbeat_s=13.0, lost=True))[-1]
    assert bursty == "Link LOST  loss 12.5 %: 123k in 4321 bursts  gap 13.2 s  heartbeat 13.0 s ago"
    assert status_lines(s, _link(lost_frames=1, bursts=1))[-1].startswith("Link ok  loss 0.0 %: 1 in 1 burst ")
    calm_state = State(velocity_ned=(-0.01, 0.0, -0.04), position_enu=(0, 0, -0.02))
    calm = "\n".join(status_lines(calm_state, _link()))
    assert "Vel N 0.0 E 0.0 D 0.0 m/s" in calm and "Alt 0.0 m" in calm and "U -0.02 m" in calm


def _status_text(app: GcsApp) -> str:
    return str(app.screen.query_one("#status", Static).render())


def _events(app: GcsApp) -> list[str]:
    flight = next(s for s in app.screen_stack if isinstance(s, FlightScreen))
    return _lines(flight, "#events")


def _lines(screen: object, selector: str) -> list[str]:
    return list(screen.query_one(selector, Log).lines)  # type: ignore[attr-defined]


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await pilot.pause(0.1)


def _alt_on_screen(app: GcsApp) -> float | None:
    m = re.search(r"Alt (-?\d+\.\d) m", _status_text(app))
    return float(m.group(1)) if m else None


@pytest.mark.timeout(150)
def test_fly_the_sim_from_the_tui() -> None:
    app = GcsApp(sim=True, sim_speed=4.0)

    async def main() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen = app.screen
            assert isinstance(screen, FlightScreen)
            assert app.sim is not None and app.sim.proc is not None and app.sim.proc.poll() is None
            await _until(pilot, lambda: screen.vehicle is not None
                         and "Mode AUTO.LOITER" in _status_text(app), 20.0, "connected, AUTO.LOITER shown")
            v = screen.vehicle
            assert v is not None
            await _until(pilot, lambda: v.state.landed_state == "ON_GROUND" and v.state.home is not None,
                         10.0, "on the ground with home")

            for law in ("pid", "csmc", "tsta", "astrl"):  # astrl (the default) -> ... -> astrl
                await pilot.press("c")
                await _until(pilot, lambda law=law: f"Law {law}" in _status_text(app), 10.0, f"law {law}")
            assert v.state.law == 2
            assert any(line.endswith("tsta → astrl: accepted") for line in _events(app))

            await pilot.press("a")
            await _until(pilot, lambda: v.state.armed and "ARMED" in _status_text(app), 10.0, "armed")
            assert "arm: accepted" in _events(app)

            await pilot.press("t")
            await _until(pilot, lambda: (v.state.position_enu or (0, 0, 0))[2] > 1.5
                         and (_alt_on_screen(app) or 0.0) >= 1.5, 20.0, "above 1.5 m")
            assert "take off: accepted" in _events(app)
            assert "IN_AIR" in _status_text(app) or "TAKEOFF" in _status_text(app)

            await pilot.press("d")  # refused in the air: the answer is logged, not raised
            await _until(pilot, lambda: any(line.startswith("disarm: ") and "accepted" not in line
                                            for line in _events(app)), 10.0, "disarm refused")
            assert v.state.armed
            assert not any("Traceback" in line for line in _events(app))

            # a 3-waypoint mission from the mission screen: add (form, Enter) x3, upload, start
            await pilot.press("m")
            await _until(pilot, lambda: isinstance(app.screen, MissionScreen), 5.0, "mission screen")
            mission = app.screen
            for _ in range(3):
                await pilot.press("n")
                await _until(pilot, lambda: isinstance(app.screen, FormScreen), 5.0, "waypoint form")
                await pilot.press("enter")
                await _until(pilot, lambda: app.screen is mission, 5.0, "form closed")
            assert [(w.e_m, w.n_m, w.u_m) for w in screen.session.plan.waypoints] == [
                (0.0, 0.0, 2.5), (1.0, 0.0, 2.5), (2.0, 0.0, 2.5)]
            assert mission.query_one("#waypoints", DataTable).row_count == 3
            await pilot.press("u")
            await _until(pilot, lambda: "upload: done — 3 items" in _lines(mission, "#messages"), 15.0, "upload")
            await pilot.press("S")
            await _until(pilot, lambda: v.state.mission is not None and v.state.mission.state == "COMPLETE",
                         40.0, "mission complete")
            assert v.state.position_enu is not None
            assert math.dist(v.state.position_enu, (2.0, 0.0, 2.5)) < 0.3
            await _until(pilot, lambda: "item 3/3 COMPLETE" in str(mission.query_one("#progress", Static).render()),
                         5.0, "progress shown")
            await pilot.press("escape")
            await _until(pilot, lambda: app.screen is screen, 5.0, "back to flight")

            # the objective (1, 1, 1), flown to, then the Experiment I gust from the form's preset
            await pilot.press("o")
            await _until(pilot, lambda: isinstance(app.screen, FormScreen), 5.0, "objective form")
            await pilot.press("enter")  # "Set & fly" with the default 1, 1, 1
            await _until(pilot, lambda: math.dist(v.state.position_enu or (0, 0, 0), (1, 1, 1)) < 0.15,
                         30.0, "at the objective")
            # before the gust the live score covers everything since the objective was set; once the gust is in
            # WIND_COV its window is the gust's, which starts later: wait for that one, not a stale all-of-it score
            await _until(pilot, lambda: screen.session.hover.score is not None, 10.0, "a score before the gust")
            t_all_s = screen.session.hover.score.window_s[0]
            await pilot.press("g")
            await _until(pilot, lambda: isinstance(app.screen, FormScreen), 5.0, "gust form")
            gust_form = app.screen
            gust_form.query_one("#field-min", Input).value = "1"
            await pilot.click("#preset-0")  # "Send Experiment I": 3-5 m/s from 225 deg for 25 s, in one press
            await _until(pilot, lambda: app.screen is screen, 5.0, "gust form closed")
            await _until(pilot, lambda: any(line.startswith("gust 3–5 m/s from 225° for 25 s")
                                            and line.endswith(": accepted") for line in _events(app)),
                         10.0, "gust accepted")
            await _until(pilot, lambda: v.state.wind is not None and v.state.wind.speed_m_s > 2.5, 10.0,
                         "wind from the gust")
            await _until(pilot, lambda: screen.session.hover.score is not None
                         and screen.session.hover.score.window_s[0] > t_all_s + 1.0
                         and screen.session.hover.score.window_s[1] - screen.session.hover.score.window_s[0] > 3,
                         20.0, "hover score over the gust")
            sc = screen.session.hover.score
            assert sc is not None and sc.objective_enu_m == [1.0, 1.0, 1.0] and sc.rms_3d_m < 0.3
            hover_text = str(screen.query_one("#hover", Static).render())
            assert f"RMS {sc.rms_3d_m:.3f} m" in hover_text or "RMS 0." in hover_text
            assert "wind" in (screen.query_one("#track", TrackPlot).border_subtitle or "")

            await pilot.press("ctrl+q")  # in the air: the first ctrl+q only warns
            await _until(pilot, lambda: any(line.startswith("the vehicle is flying: ctrl+q again")
                                            for line in _events(app)), 5.0, "quit warning")
            assert app.is_running and app.sim is not None and app.sim.proc is not None
            assert app.sim.proc.poll() is None
            await pilot.press("ctrl+q")
        assert app.sim is not None and app.sim.proc is not None
        assert app.sim.proc.poll() is not None

    try:
        asyncio.run(main())
    finally:
        if app.sim is not None:
            app.sim.stop()


@pytest.mark.parametrize("argv", [["tui", "--connect", "bogus://x"], ["nonsense"],
                                  ["tui", "--sim", "--connect", "udpin://0.0.0.0:1"]])
def test_cli_bad_arguments_exit_2_with_one_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = call_main(gcs_main, argv, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and re.match(r"gcs( tui)?: error: ", lines[0]), err
    assert out == ""


def test_the_console_script_exits_2_with_one_line() -> None:
    """End to end, once: the installed ``gcs`` script gives main()'s exit code and its one line."""
    r = subprocess.run([str(GCS), "nonsense"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gcs: error: "), r.stderr
    assert r.stdout == ""


@pytest.mark.timeout(90)
def test_record_a_sim_session(tmp_path: Path) -> None:
    rec = tmp_path / "session.mcap"
    app = GcsApp(sim=True, sim_speed=4.0, record=rec)

    async def main() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen = app.screen
            assert isinstance(screen, FlightScreen)
            await _until(pilot, lambda: screen.vehicle is not None and "Mode " in _status_text(app), 20.0,
                         "connected")
            await pilot.press("a")
            await _until(pilot, lambda: "arm: accepted" in _events(app), 10.0, "armed")
            await pilot.press("ctrl+q")

    try:
        asyncio.run(main())
    finally:
        if app.sim is not None:
            app.sim.stop()
    assert app.sim is not None and app.sim.proc is not None and app.sim.proc.poll() is not None
    assert app.sim.log_path == tmp_path / "session-sim-vehicle.log" and app.sim.log_path.exists()
    topics = read_topics(rec)
    events = [msg for _, _, msg in topics["/gcs/events"]]
    assert {"kind": "command", "data": {"command": 400, "params": [1, None, None, None, None, None, None],
                                        "component": 1, "result": "MAV_RESULT_ACCEPTED"}} in events
    assert len(topics["/mavlink/HEARTBEAT"]) > 0


@pytest.mark.timeout(90)
def test_params_screen_and_record_toggle(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # `s` without --record writes flights/<UTC>.mcap here
    app = GcsApp(sim=True, sim_speed=4.0)

    async def main() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen = app.screen
            assert isinstance(screen, FlightScreen)
            await _until(pilot, lambda: screen.vehicle is not None and "Mode " in _status_text(app), 20.0,
                         "connected")
            v = screen.vehicle
            assert v is not None

            await pilot.press("s")
            await _until(pilot, lambda: any(line.startswith("recording to flights/") for line in _events(app)),
                         5.0, "recording started")
            first = screen.session.record_path
            assert first is not None and first.parent == Path("flights")

            await pilot.press("p")
            await _until(pilot, lambda: isinstance(app.screen, ParamsScreen), 5.0, "params screen")
            params = app.screen
            message = lambda: str(params.query_one("#message", Static).render())  # noqa: E731
            await _until(pilot, lambda: re.fullmatch(r"\d+ parameters, downloaded in \d+\.\d s", message()) is not None,
                         20.0, "parameter list")
            table = params.query_one("#params", DataTable)
            total = table.row_count
            assert total == len(params.values) > 20 and "CTL_LAW" in params.values

            params.query_one("#search", Input).value = "takeoff"
            await _until(pilot, lambda: table.row_count == 1, 5.0, "search narrowed to one row")
            assert table.get_row_at(0)[0] == "MIS_TAKEOFF_ALT"

            async def edit(text: str) -> FormScreen:
                table.focus()
                await pilot.press("enter")
                await _until(pilot, lambda: isinstance(app.screen, FormScreen), 5.0, "value form")
                form = app.screen
                assert isinstance(form, FormScreen)
                form.query_one("#field-value", Input).value = text
                form.query_one("#field-value", Input).focus()
                await pilot.press("enter")
                return form

            form = await edit("high")  # refused by the form: stays open with the reason
            await pilot.pause(0.2)
            assert app.screen is form and "not a number" in str(form.query_one("#error", Static).render())
            await pilot.press("escape")
            await _until(pilot, lambda: app.screen is params, 5.0, "form cancelled")

            # the vehicle's metadata (COMPONENT_METADATA + FTP): unit, range, default, checked before sending
            await _until(pilot, lambda: 1 in params.metadata, 20.0, "parameter metadata")
            assert [str(c) for c in table.get_row_at(0)] == ["MIS_TAKEOFF_ALT", "2.5", "REAL32", "1", "m",
                                                            "0.3..100", "2.5"]
            details = lambda: str(params.query_one("#details", Static).render())  # noqa: E731
            assert "Takeoff height above home" in details() and "range 0.3..100" in details()
            form = await edit("500")  # a number, but above the metadata's maximum: refused here, nothing sent
            await _until(pilot, lambda: "above its maximum 100" in str(form.query_one("#error", Static).render()),
                         5.0, "refused by the metadata")
            assert app.screen is form and message() == "not sent: MIS_TAKEOFF_ALT: 500 is above its maximum 100"
            await pilot.press("escape")
            await _until(pilot, lambda: app.screen is params, 5.0, "form cancelled")

            await edit("3.5")
            await _until(pilot, lambda: "confirmed" in message(), 10.0, "set confirmed")
            assert await asyncio.wait_for(v.get_param("MIS_TAKEOFF_ALT"), 5.0) == pytest.approx(3.5)
            assert table.get_row_at(0)[1] == "3.5 *"  # differs from its default

            params.query_one("#search", Input).value = "ctl_law"  # an enumeration: set by its name
            await _until(pilot, lambda: table.row_count == 1 and table.get_row_at(0)[0] == "CTL_LAW", 5.0,
                         "CTL_LAW row")
            assert str(table.get_row_at(0)[1]) == "2 ASTRL" and str(table.get_row_at(0)[5]) == "4 values"
            await edit("tsta")
            await _until(pilot, lambda: "CTL_LAW = 1 (confirmed" in message(), 10.0, "law set by name")
            assert str(table.get_row_at(0)[1]) == "1 TSTA *"

            await pilot.press("escape")
            await _until(pilot, lambda: app.screen is screen, 5.0, "back to flight")
            await pilot.press("s")
            await _until(pilot, lambda: any(line == f"recording stopped: {first}" for line in _events(app)),
                         5.0, "recording stopped")
            await pilot.press("ctrl+q")

    try:
        asyncio.run(main())
    finally:
        if app.sim is not None:
            app.sim.stop()
    files = list((tmp_path / "flights").glob("*.mcap"))
    assert len(files) == 1
    topics = read_topics(files[0])
    sets = [m for _, _, m in topics["/gcs/tx/PARAM_SET"]]
    assert [(m["param_id"], m["param_value"]) for m in sets if m["param_id"] == "MIS_TAKEOFF_ALT"] == [
        ("MIS_TAKEOFF_ALT", 3.5)]  # 500 was refused before sending
    objective = [m for _, _, m in topics["/gcs/events"] if m["kind"] == "objective"]
    assert objective == [{"kind": "objective", "data": {"enu_m": [1.0, 1.0, 1.0]}}]
    assert len(topics.get("/gcs/hover_score", [])) > 0
