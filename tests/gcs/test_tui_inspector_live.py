"""The inspector screen against our real ``sim-vehicle`` (started by the app, ``--speed 4``, recording), at 80×24:
the vehicle's messages with rates in the stream's proportions, a field picked and plotted live, the flight screen
still updating underneath; then a flood of garbage and of valid frames from hundreds of forged system ids: at most
64 sources, the vehicle's kept, the flight screen and the inspector still following the vehicle; finally
``gcs plot`` on the recording. Every wait is bounded; the app stops its vehicle.
"""

from __future__ import annotations

import asyncio
import re
import socket
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from textual.widgets import DataTable

from gcs.cli import main as gcs_main
from gcs.client.inspector import MAX_SOURCES
from gcs.plot.series import load, parse_spec
from gcs.tui import GcsApp
from gcs.tui.flight import FlightScreen
from gcs.tui.inspector import InspectorScreen
from link.codec import Codec
from link.dialect import mav
from tests.fuzz.datagrams import send

FORGED = [(s, c) for s in range(2, 252) for c in (1, 2)]  # 500 (sysid, compid) pairs that are not the vehicle


def _t_on_screen(flight: FlightScreen) -> float | None:
    m = re.search(r" t (\d+\.\d) s", str(flight.query_one("#status").render()))
    return float(m.group(1)) if m else None


def _forge(port: int) -> int:
    """One valid ATTITUDE and HEARTBEAT from each forged source, to the app's port; frames sent."""
    n = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for sysid, compid in FORGED:
            c = Codec(sysid=sysid, compid=compid)
            for m in (mav.MAVLink_attitude_message(1, 0.5, 0.5, 0.5, 0, 0, 0),
                      mav.MAVLink_heartbeat_message(2, 12, 0x81, 4 << 16 | 3 << 24, 4, 3)):
                s.sendto(c.encode(m), ("127.0.0.1", port))
                n += 1
            if n % 100 == 0:
                time.sleep(0.002)  # a fast flood, not one the kernel's buffer drops
    return n


async def _fly(record: Path) -> dict[str, object]:
    app = GcsApp(sim=True, sim_speed=4.0, record=record)
    out: dict[str, object] = {}
    async with app.run_test(size=(80, 24)) as pilot:
        flight = next(s for s in app.screen_stack if isinstance(s, FlightScreen))

        async def until(cond: Callable[[], bool], timeout_s: float, what: str) -> None:
            deadline = time.monotonic() + timeout_s
            while not cond():
                assert time.monotonic() < deadline, f"timed out waiting for {what}"
                await pilot.pause(0.1)

        await until(lambda: flight.vehicle is not None and _t_on_screen(flight) is not None, 60.0, "connected")
        await pilot.press("i")
        await until(lambda: isinstance(app.screen, InspectorScreen), 5.0, "the inspector")
        insp = app.screen
        assert isinstance(insp, InspectorScreen)

        def rows() -> dict[str, object]:
            return {str(r.key): r for r in (insp.snap.rows if insp.snap is not None else [])}

        want = ("1:1 ATTITUDE", "1:1 HEARTBEAT", "1:1 LOCAL_POSITION_NED", "1:1 DEBUG_FLOAT_ARRAY[CTL]",
            "1:1 NAMED_VALUE_FLOAT[U1]", "1:1 NAMED_VALUE_FLOAT[U4]")  # one row per name
        await until(lambda: all(k in rows() for k in want), 20.0, "the vehicle's messages listed")
        t0 = _t_on_screen(flight) or 0.0
        scores0 = flight.session.hover.scores
        shown: set[float | None] = set()
        for _ in range(60):  # 6 s: a full rate window of both streams; the flight screen's status meanwhile
            await pilot.pause(0.1)
            shown.add(_t_on_screen(flight))
        out["flight_redraws"] = len(shown)
        out["flight_slowdown"] = flight.status_pacer.peak_slowdown
        r = rows()
        out["rate_ratio"] = r["1:1 ATTITUDE"].rate_hz / r["1:1 HEARTBEAT"].rate_hz  # type: ignore[attr-defined]
        # the flight screen underneath kept updating (its status timer and its models)
        out["flight_advanced_s"] = (_t_on_screen(flight) or 0.0) - t0
        out["scores_grew"] = flight.session.hover.scores - scores0  # rescored every 0.5 s of vehicle time

        messages = insp.query_one("#messages", DataTable)
        messages.move_cursor(row=list(rows()).index("1:1 ATTITUDE"))
        await pilot.press("enter")
        fields = insp.query_one("#fields", DataTable)
        await until(lambda: fields.row_count >= 7, 5.0, "ATTITUDE's fields")
        names = [str(fields.get_row_at(i)[0]).strip("● ") for i in range(fields.row_count)]
        fields.move_cursor(row=names.index("roll"))
        await pilot.press("space")
        await until(lambda: insp.snap is not None and insp.snap.series and insp.snap.series[0].t_s.size > 50,
                    10.0, "roll plotted")
        roll = insp.snap.series[0]  # type: ignore[union-attr]
        out["roll_unit"], out["roll_max_abs"] = roll.unit, float(abs(roll.values).max())

        assert app.sim is not None
        port = int(app.sim.url.rsplit(":", 1)[1])
        stats = flight.vehicle.vehicle._codec.stats  # type: ignore[union-attr]
        bad0 = stats.bad
        sent_garbage = await asyncio.to_thread(send, port, 1000, 5)
        out["forged_frames"] = await asyncio.to_thread(_forge, port)
        out["garbage"] = sum(sent_garbage.values())
        inspector = flight.vehicle.vehicle.inspector  # type: ignore[union-attr]
        t_sent, last, quiet_since = time.monotonic(), (-1, -1), time.monotonic()
        while time.monotonic() - quiet_since < 1.0:  # until the client has read the backlog: no new bad, no refused
            assert time.monotonic() - t_sent < 120.0, "the flood's backlog never drained"
            now = (stats.bad, inspector.refused_frames)
            if now != last:
                last, quiet_since = now, time.monotonic()
            await pilot.pause(0.1)
        out["drain_s"] = round(quiet_since - t_sent, 2)
        out["bad_frames"] = stats.bad - bad0
        att1 = rows()["1:1 ATTITUDE"].count  # type: ignore[attr-defined]
        seen: list[float] = []

        def advanced() -> bool:  # a forged frame's time_boot_ms may still be on screen: look for 2 s of progress
            t = _t_on_screen(flight)
            if t is not None:
                seen.append(t)
            return any(2.0 <= b - a <= 60.0 for i, a in enumerate(seen) for b in seen[i + 1:])
        await until(advanced, 30.0, "the flight screen after the flood")
        await until(lambda: rows()["1:1 ATTITUDE"].count > att1 + 50, 30.0,  # type: ignore[attr-defined]
                    "the inspector after the flood")
        snap = insp.snap
        assert snap is not None
        out["sources"], out["refused"] = snap.sources, snap.refused_sources
        out["vehicle_kept"] = "1:1 ATTITUDE" in rows() and "1:1 HEARTBEAT" in rows()
        out["plot_still_live"] = bool(snap.series) and snap.series[0].t_s.size > 50
        await pilot.press("escape")
        await until(lambda: app.screen is flight, 5.0, "back to the flight screen")
        await pilot.press("ctrl+q")
    assert app.sim is not None and app.sim.proc is not None and app.sim.proc.poll() is not None
    return out


@pytest.mark.timeout(300)
def test_inspector_on_the_real_vehicle_and_under_a_flood(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    record = tmp_path / "flight.mcap"
    app_out = asyncio.run(_fly(record))
    assert 40.0 <= app_out["rate_ratio"] <= 60.0, app_out  # ATTITUDE 50 Hz : HEARTBEAT 1 Hz, at any sim speed
    assert app_out["flight_advanced_s"] > 5.0 and app_out["scores_grew"] >= 2, app_out
    # its status redraws went on at least at the pacer's floor (2 Hz), behind the inspector
    assert app_out["flight_redraws"] >= 10, app_out
    assert app_out["roll_unit"] == "rad" and app_out["roll_max_abs"] < 0.5, app_out
    assert app_out["garbage"] == 1000 and app_out["forged_frames"] == 2 * len(FORGED), app_out
    assert app_out["bad_frames"] > 0, app_out
    assert app_out["sources"] == MAX_SOURCES and app_out["refused"] > 0, app_out
    assert app_out["vehicle_kept"] and app_out["plot_still_live"], app_out

    # the recording holds the flood too (the fuzz's frames claim sysid 1 with other compids): @1:1 is the autopilot
    png = record.with_suffix(".png")
    code = gcs_main(["plot", str(record), "ATTITUDE.roll@1:1", "LOCAL_POSITION_NED.z@1:1", "--png", str(png)])
    assert code == 0 and capsys.readouterr().out == f"wrote {png}\n" and png.stat().st_size > 20_000
    code = gcs_main(["plot", str(record), "LOCAL_POSITION_NED.z@1:1", "--size", "100x30"])
    out = capsys.readouterr().out
    assert code == 0 and out.splitlines()[-2].startswith("modes: 0.0 s AUTO.LOITER, "), out.splitlines()[-2][:200]
    data = load(record, [parse_spec("ATTITUDE.roll@1:1")])
    assert [s.label for s in data.series] == ["ATTITUDE.roll@1:1"] and data.series[0].t_s.size > 1000
