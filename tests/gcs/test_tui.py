"""The Textual ground station against a real ``sim-vehicle`` subprocess (started by the app, ``--speed 4``).

Every wait is bounded by a deadline; each test runs its own event loop with ``asyncio.run``.
"""

from __future__ import annotations

import asyncio
import re
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from textual.pilot import Pilot
from textual.widgets import Log, Static

from gcs.client import LinkHealth, State
from gcs.client.state import Geodetic
from gcs.recorder import read_topics
from gcs.tui import GcsApp
from gcs.tui.flight import FlightScreen
from gcs.tui.status import next_law, status_lines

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
    calm_state = State(velocity_ned=(-0.01, 0.0, -0.04), position_enu=(0, 0, -0.02))
    calm = "\n".join(status_lines(calm_state, _link()))
    assert "Vel N 0.0 E 0.0 D 0.0 m/s" in calm and "Alt 0.0 m" in calm and "U -0.02 m" in calm


def _status_text(app: GcsApp) -> str:
    return str(app.screen.query_one("#status", Static).render())


def _events(app: GcsApp) -> list[str]:
    return list(app.screen.query_one("#events", Log).lines)


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await pilot.pause(0.1)


def _alt_on_screen(app: GcsApp) -> float | None:
    m = re.search(r"Alt (-?\d+\.\d) m", _status_text(app))
    return float(m.group(1)) if m else None


@pytest.mark.timeout(90)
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

            await pilot.press("g")
            await _until(pilot, lambda: any(line.startswith("gust ") and line.endswith(": accepted")
                                            for line in _events(app)), 10.0, "gust accepted")
            await _until(pilot, lambda: v.state.wind is not None and v.state.wind.speed_m_s > 2.5, 10.0,
                         "wind from the gust")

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
def test_cli_bad_arguments_exit_2_with_one_line(argv: list[str]) -> None:
    r = subprocess.run([str(GCS), *argv], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and re.match(r"gcs( tui)?: error: ", lines[0]), r.stderr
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
