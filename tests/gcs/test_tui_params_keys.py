"""The params screen's Escape at 80x24, no vehicle: out of the search box first (the filter kept, the table
focused), off the screen only on a second Escape (it used to close the screen from the search box)."""

from __future__ import annotations

import asyncio

from textual.app import App
from textual.widgets import DataTable, Input

from gcs.tui.params import ParamsScreen
from gcs.tui.session import Session


class _Base(App[None]):
    pass


def test_escape_leaves_the_search_box_before_the_screen() -> None:
    async def go() -> None:
        app = _Base()
        async with app.run_test(size=(80, 24)) as pilot:
            screen = ParamsScreen(Session())
            await app.push_screen(screen)
            await pilot.pause()
            await pilot.press("slash")
            await pilot.press("c", "t", "l")
            search = screen.query_one("#search", Input)
            assert search.has_focus and search.value == "ctl"
            await pilot.press("escape")
            await pilot.pause()
            assert app.screen is screen and screen.query_one("#params", DataTable).has_focus
            assert search.value == "ctl"
            await pilot.press("escape")
            await pilot.pause()
            assert app.screen is not screen

    asyncio.run(go())
