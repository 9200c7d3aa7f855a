"""The mission screen's ``o`` / ``w`` keys at 80x24 with Textual's pilot, no vehicle: a bad file is refused
in the form with its PATH:LINE reason; a good one fills the table (placed around the file's planned home);
saving without the vehicle's HOME_POSITION says so instead of writing a file."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from textual.app import App

from gcs.files import ParamEntry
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
            # the file's geofence (an inclusion circle, an exclusion polygon) and rally point: the v views
            shapes = app.session.fence.shapes
            assert sorted((s.inclusion, len(s.vertices_en_m), s.radius_m) for s in shapes) == \
                [(False, 4, 0.0), (True, 0, 30.0)]
            assert len(app.session.rally.points) == 1 and app.session.rally.points[0][2] == 5
            await pilot.press("w")
            await pilot.pause()
            assert isinstance(app.screen, MissionScreen)  # no HOME_POSITION: no form, a message instead
            assert not list(tmp_path.glob("*.plan"))

    asyncio.run(go())


def test_mission_screen_save_keeps_fence_and_rally(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``w`` writes the editor's mission with the session's fence and rally, and ``o`` reads all three back."""
    from gcs.client.state import Home
    from gcs.files import read_any_plan as read_plan
    from gcs.tui import file_dialogs

    plan = read_plan(FIX / "qgc_sample.plan")
    assert plan.home is not None
    monkeypatch.setattr(file_dialogs, "_home", lambda screen: Home(*plan.home))  # as the vehicle's HOME_POSITION
    out = tmp_path / "out.plan"

    async def go() -> None:
        app = _App()
        async with app.run_test(size=(80, 24)) as pilot:
            for key, path in (("o", FIX / "qgc_sample.plan"), ("w", out)):
                await pilot.press(key)
                await pilot.pause()
                app.screen.query_one("#field-path").value = str(path)
                await pilot.press("enter")
                await pilot.pause()
            assert isinstance(app.screen, MissionScreen)

    asyncio.run(go())
    back = read_plan(out)
    assert (len(back.mission), len(back.fence), len(back.rally)) == (4, len(plan.fence), 1)
    assert [i.command for i in back.fence] == [i.command for i in plan.fence]


def test_diff_screen_lists_what_differs_first_in_plain_words() -> None:
    """``D``'s table: a partial file against the vehicle puts the rows that differ first, then the file's own,
    then the many the vehicle alone has; equal rows are left out; the status reads as words."""
    from textual.widgets import DataTable

    from gcs.files.params_ops import DiffRow, ParamSet, diff_params
    from gcs.tui.file_dialogs import DiffScreen

    file_rows = [ParamEntry("ZZ_CHANGED", 2.0), ParamEntry("AA_SAME", 1.0), ParamEntry("MM_FILE_ONLY", 5.0)]
    vehicle = [ParamEntry("ZZ_CHANGED", 3.0), ParamEntry("AA_SAME", 1.0)] + [
        ParamEntry(f"B{i:02d}_VEHICLE", float(i)) for i in range(20)]
    rows: list[DiffRow] = diff_params(ParamSet.from_entries("f", file_rows), ParamSet.from_entries("v", vehicle))

    class _Diff(App[None]):
        def on_mount(self) -> None:
            self.push_screen(DiffScreen("f vs vehicle", rows))

    async def go() -> list[list[str]]:
        app = _Diff()
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.pause()
            table = app.screen.query_one(DataTable)
            return [[str(c) for c in table.get_row_at(i)] for i in range(table.row_count)]

    got = asyncio.run(go())
    assert got[0] == ["ZZ_CHANGED", "2", "3", "differs"]
    assert got[1] == ["MM_FILE_ONLY", "5", "-", "only in file"]
    assert len(got) == 22 and {r[3] for r in got[2:]} == {"only on vehicle"}
