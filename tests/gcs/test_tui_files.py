"""The mission screen's ``o`` / ``w`` keys at 80x24 with Textual's pilot, no vehicle: a bad file is refused
in the form with its PATH:LINE reason; a good one fills the table (placed around the file's planned home);
saving without the vehicle's HOME_POSITION says so instead of writing a file."""

from __future__ import annotations

import asyncio
from pathlib import Path

from textual.app import App

from gcs.tui.forms import FormScreen
from gcs.tui.mission import MissionScreen
from gcs.tui.session import Session

FIX = Path(__file__).parent / "files_fixtures"


class _App(App[None]):
    def __init__(self) -> None:
        super().__init__()
        self.session = Session()

    def on_mount(self) -> None:
        self.push_screen(MissionScreen(self.session))


def test_mission_screen_open_and_save_keys(tmp_path: Path) -> None:
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t3\t16\t0\t0\t0\t0\t37\t126\n")

    async def go() -> None:
        app = _App()
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.pause()
            await pilot.press("o")
            await pilot.pause()
            form = app.screen
            assert isinstance(form, FormScreen)
            form.query_one("#field-path").value = str(bad)
            await pilot.press("enter")
            await pilot.pause()
            assert app.screen is form  # refused: the form stays, with the file's line
            assert f"{bad}:2: expected 12 fields" in str(form.query_one("#error").render())
            form.query_one("#field-path").value = str(FIX / "qgc_sample.plan")
            await pilot.press("enter")
            await pilot.pause()
            screen = app.screen
            assert isinstance(screen, MissionScreen)
            assert len(app.session.plan.waypoints) == 4
            assert [w.command for w in app.session.plan.waypoints] == [22, 16, 178, 21]
            assert abs(app.session.plan.waypoints[1].n_m - 2.22) < 0.05  # 0.00002 deg north of home
            await pilot.press("w")
            await pilot.pause()
            assert isinstance(app.screen, MissionScreen)  # no HOME_POSITION: no form, a message instead
            assert not list(tmp_path.glob("*.plan"))

    asyncio.run(go())
