"""``gcs tui --replay``: the flight screen driven by a recording (Textual pilot), its keys, its bad arguments.

The recordings are written by ``tests/gcs/analyse_logs.py`` (our Recorder, pymavlink frames: a 40 s hover at
(1.1, 1, 1) with a gust from 10 s to 30 s and a recorded objective). No socket and no process: the replay
transport has neither. Every wait is bounded.
"""

from __future__ import annotations

import asyncio
import re
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from textual.pilot import Pilot
from textual.widgets import Log, Static

from gcs.cli import main as gcs_main
from gcs.client.replay import ReplayClock, ReplaySource, ReplayVehicle
from gcs.tui import GcsApp
from gcs.tui.replay import ReplayFlightScreen, clock_text, event_text
from tests.gcs.analyse_logs import RATE_HZ, SynthFlight, constant, write_flight


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "hover.mcap"
    return write_flight(path, SynthFlight(constant((0.1, 0.0, 0.0)), duration_s=40.0, objectives=[(1.0, 1.0, 1.0)]))


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await pilot.pause(0.05)


def _screen(app: GcsApp) -> ReplayFlightScreen:
    screen = app.screen
    assert isinstance(screen, ReplayFlightScreen)
    return screen


def _title(app: GcsApp) -> str:
    return str(_screen(app).query_one("#status", Static).border_title)


def _status(app: GcsApp) -> str:
    return str(_screen(app).query_one("#status", Static).render())


def _events(app: GcsApp) -> list[str]:
    return list(_screen(app).query_one("#events", Log).lines)


def _elapsed(app: GcsApp) -> float:
    m = re.search(r"REPLAY (\d+):(\d+\.\d)", _title(app))
    assert m, _title(app)
    return int(m.group(1)) * 60 + float(m.group(2))


def _positions_up_to(source: ReplaySource, pos_ns: int) -> int:
    """LOCAL_POSITION_NED frames the client takes up to ``pos_ns``: every datagram of the synthetic flight holds
    one, but the first one's comes before the first HEARTBEAT (the client, live or replaying, takes nothing of a
    vehicle before it has found it)."""
    return sum(1 for t, _ in source.datagrams if t <= pos_ns) - 1


def test_source_reads_the_received_frames_and_events(flight: Path) -> None:
    src = ReplaySource.load(flight)
    assert len(src.datagrams) == 40 * RATE_HZ + 1 and abs(src.duration_s - 40.0) < 1e-6
    assert src.refused == 0 and not src.recovered
    assert [(k, d) for _, k, d in src.events] == [("objective", {"enu_m": [1.0, 1.0, 1.0]})]
    assert clock_text(75.25) == "1:15.2" and clock_text(3725) == "1:02:05"
    assert event_text(3.0, "objective", {"enu_m": [1, 1, 1]}) == "[rec 0:03.0] objective (1, 1, 1) m ENU"
    # the law event ({"law", "ctl_law"}, gcs/client/actions.py) once read "law law pid, ctl_law 3"
    assert event_text(2.0, "law", {"law": "pid", "ctl_law": 3}) == "[rec 0:02.0] law pid (CTL_LAW 3)"


def test_clock_pauses_seeks_and_clamps() -> None:
    c = ReplayClock(1_000_000_000, 11_000_000_000, rate=1.0)
    c.set_paused(True)
    t0 = c.now_ns()
    time.sleep(0.02)
    assert c.now_ns() == t0  # paused: the link's clock stands still (no LOST)
    assert c.seek(50_000_000_000) == 11_000_000_000 and c.at_end
    assert c.seek(-5) == 1_000_000_000
    assert c.set_rate(1000) == 64.0 and c.set_rate(0.0001) == 1 / 64
    with pytest.raises(ValueError):
        ReplayClock(0, 1, rate=float("nan"))


@pytest.mark.slow  # about 10 s of replay through the Textual pilot
@pytest.mark.timeout(120)
def test_replay_drives_the_flight_screen_with_pause_seek_and_rate(flight: Path) -> None:
    source = ReplaySource.load(flight)
    app = GcsApp(replay=source, replay_rate=4.0)

    async def main() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen = _screen(app)
            await _until(pilot, lambda: "Mode AUTO.LOITER" in _status(app) and "REPLAY" in _title(app), 20,
                         "the recorded mode on screen")
            assert "Pos E 1.10 N 1.00 U 1.00 m" in _status(app) and "Alt " in _status(app)
            assert "×4" in _title(app)
            await _until(pilot, lambda: any("objective (1, 1, 1) m ENU" in e for e in _events(app)), 10,
                         "the recorded objective in the event log")
            assert screen.session.objective_enu_m == (1.0, 1.0, 1.0)
            assert any(e.startswith("replaying ") and "nothing is sent" in e for e in _events(app))

            # commands: refused at once, with one line; nothing encoded, nothing sent
            await pilot.press("a")
            await _until(pilot, lambda: any(e.startswith("arm: ReplayRefused") for e in _events(app)), 10,
                         "arm refused")
            tv = screen.session.vehicle
            assert tv is not None and isinstance(tv.vehicle, ReplayVehicle)
            assert tv.vehicle._codec.stats.frames_out == 0 and tv.vehicle.replay.send_errors == 0

            # pause: the position stands still and the link is not LOST
            await pilot.press("space")
            await _until(pilot, lambda: "PAUSED" in _title(app), 5, "paused")
            held = _elapsed(app)
            await pilot.pause(1.0)
            assert _elapsed(app) == held and "LOST" not in _status(app)

            # rate: halve and double
            await pilot.press("minus")
            await _until(pilot, lambda: "×2 PAUSED" in _title(app), 5, "rate ×2")
            await pilot.press("plus")
            await pilot.press("equals_sign")
            await _until(pilot, lambda: "×8 PAUSED" in _title(app), 5, "rate ×8")

            # seek forward 10 s (paused): the state catches up, every position reaches the hover score
            await pilot.press("full_stop")
            await _until(pilot, lambda: abs(_elapsed(app) - (held + 10.0)) < 0.11, 5, "+10 s")
            target = screen.clock.now_ns()
            want = _positions_up_to(source, target)
            await _until(pilot, lambda: screen.session.hover.samples == want, 10, "every position up to +10 s")

            # seek back 10 s: a fresh replay up to there, same models as a straight play would have
            await pilot.press("comma")
            await _until(pilot, lambda: abs(_elapsed(app) - held) < 0.11, 5, "-10 s")
            back = screen.clock.now_ns()
            want_back = _positions_up_to(source, back)
            await _until(pilot, lambda: screen.session.vehicle is not None and screen.session.vehicle is not tv
                         and screen.session.hover.samples == want_back, 20, "replayed up to -10 s")
            assert screen.session.objective_enu_m == (1.0, 1.0, 1.0)  # the recorded objective again
            assert any("objective (1, 1, 1) m ENU" in e for e in _events(app))

            # resume to the end: the status says so, and no LOST alarm
            await pilot.press("space")
            await _until(pilot, lambda: "END OF RECORDING" in _title(app), 30, "the end of the recording")
            await pilot.pause(4.5)  # longer than LOST_AFTER_S: the clock stopped with the recording
            assert "LOST" not in _status(app) and "END OF RECORDING" in _title(app)
            assert screen.session.hover.samples == len(source.datagrams) - 1
            assert screen.session.hover.score is not None
            await pilot.press("s")
            assert any(e.startswith("recording: not while replaying") for e in _events(app))
            await pilot.press("ctrl+q")  # "flying" in the recording does not ask twice
            await _until(pilot, lambda: not app.is_running, 5, "quit")

    asyncio.run(main())


@pytest.mark.slow
@pytest.mark.timeout(60)
def test_truncated_recording_replays_what_was_recovered(flight: Path, tmp_path: Path) -> None:
    data = flight.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    source = ReplaySource.load(cut)
    assert source.recovered and 0 < len(source.datagrams) < 40 * RATE_HZ
    app = GcsApp(replay=source, replay_rate=64.0)

    async def main() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await _until(pilot, lambda: any("truncated: replaying what was recovered" in e for e in _events(app)),
                         20, "the truncation said")
            await _until(pilot, lambda: "END OF RECORDING" in _title(app), 20, "the end")

    asyncio.run(main())


@pytest.mark.parametrize(("argv", "message"), [
    (["--replay", "{missing}"], "no such file"),
    (["--replay", "{notmcap}"], "not an MCAP file"),
    (["--replay", "{empty}"], "no received MAVLink frames"),
    (["--replay", "{flight}", "--rate", "0"], "--rate must be a finite number > 0"),
    (["--replay", "{flight}", "--rate", "-1"], "--rate must be a finite number > 0"),
    (["--replay", "{flight}", "--rate", "nan"], "--rate must be a finite number > 0"),
    (["--replay", "{flight}", "--rate", "inf"], "--rate must be a finite number > 0"),
    (["--replay", "{flight}", "--sim"], "--replay and --sim exclude each other"),
    (["--replay", "{flight}", "--connect", "udpin://127.0.0.1:0"], "--replay and --connect exclude each other"),
    (["--replay", "{flight}", "--forward", "udpout://127.0.0.1:9"], "--replay and --forward exclude each other"),
    (["--replay", "{flight}", "--record", "{tmp}/x.mcap"], "--replay and --record exclude each other"),
    (["--rate", "2"], "--rate needs --replay"),
    (["--forward", "udpout://127.0.0.1"], "--forward udpout://127.0.0.1: bad transport URL"),
    (["--forward", "bogus://x:1"], "unknown scheme"),
])
def test_bad_replay_and_forward_arguments_exit_2_with_one_line(argv: list[str], message: str, flight: Path,
                                                               tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                               ) -> None:
    (tmp_path / "not.mcap").write_text("hello\n")
    from gcs.recorder import Recorder

    with Recorder(tmp_path / "empty.mcap") as rec:
        rec.event("note", {"x": 1}, 1)
    names = {"missing": tmp_path / "nope.mcap", "notmcap": tmp_path / "not.mcap", "empty": tmp_path / "empty.mcap",
             "flight": flight, "tmp": tmp_path}
    with pytest.raises(SystemExit) as exc:
        gcs_main(["tui", *(a.format(**names) for a in argv)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("gcs tui: error: ") and message in err, err


@pytest.mark.slow
@pytest.mark.timeout(90)
def test_replay_feeds_the_inspector_at_the_recorded_rate(flight: Path) -> None:
    """``i`` during a replay at ×8: the inspector lists the recorded messages, and their rates are the
    recording's (the inspector runs on the replay's clock, not the wall clock)."""
    from textual.widgets import DataTable

    from gcs.tui.inspector import InspectorScreen

    app = GcsApp(replay=ReplaySource.load(flight), replay_rate=8.0)
    flight_screen: list[ReplayFlightScreen] = []

    def _title_of(app: GcsApp) -> str:
        return str(flight_screen[0].query_one("#status", Static).border_title)

    def row(name: str) -> list[str] | None:
        table = app.screen.query_one("#messages", DataTable)
        for i in range(table.row_count):
            cells = [str(c) for c in table.get_row_at(i)]
            if cells[1] == name:
                return cells
        return None

    async def main() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await _until(pilot, lambda: "Mode AUTO.LOITER" in _status(app), 20, "the recorded mode on screen")
            flight_screen.append(_screen(app))
            await pilot.press("i")
            await _until(pilot, lambda: isinstance(app.screen, InspectorScreen), 5, "the inspector")
            await _until(pilot, lambda: (r := row("LOCAL_POSITION_NED")) is not None and int(r[3]) > 8 * RATE_HZ,
                         20, "LOCAL_POSITION_NED counted for more than 8 s of recording")
            # paused, the replay's clock stands still: once the feed has caught up with it, the rate over the
            # last 5 s of recording is exact, however late a loaded machine delivered the frames at x8
            # (space plots a field on the inspector: pause on the flight screen, then look again)
            await pilot.press("escape")
            await _until(pilot, lambda: app.screen is flight_screen[0], 5, "the flight screen")
            await pilot.press("space")
            await _until(pilot, lambda: "PAUSED" in _title_of(app), 5, "paused")
            await pilot.press("i")
            await _until(pilot, lambda: isinstance(app.screen, InspectorScreen), 5, "the inspector again")
            await pilot.pause(1.0)
            cells = row("LOCAL_POSITION_NED")
            assert cells is not None and cells[0] == "1:1"
            hz = float(cells[2].split()[0])
            assert 0.7 * RATE_HZ < hz < 1.3 * RATE_HZ, cells  # the recorded rate, not 8 times it

    asyncio.run(main())
