"""The mission screen: edit waypoints (ENU m from home), upload, download, clear, start, with progress.

The waypoints live in the session's :class:`gcs.tui.models.MissionPlan` (the flight screen's track plot
draws them too); this screen only shows and edits it. Vehicle operations run in workers and report in
the screen's message line, like the flight screen's event log.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable

from textual.app import ComposeResult
from textual.binding import Binding
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, Log, Static

from gcs.client import GcsError, Vehicle
from gcs.tui import file_dialogs
from gcs.tui.forms import Field, FormScreen
from gcs.tui.models import MissionPlan, Waypoint, check_waypoint, parse_number
from gcs.tui.session import Session

COLUMNS = ("", "#", "item", "E m", "N m", "Alt m", "hold s")


def parse_waypoint(texts: dict[str, str]) -> Waypoint:
    """Waypoint form -> a checked Waypoint (ValueError with a one-line reason)."""
    return check_waypoint(Waypoint(parse_number(texts["e"], "east"), parse_number(texts["n"], "north"),
                                   parse_number(texts["u"], "altitude"), parse_number(texts["hold"], "hold")))


def progress_text(session: Session) -> str:
    """One line: the vehicle's mission progress (MISSION_CURRENT) and the plan's size."""
    v = session.vehicle
    n = len(session.plan.waypoints)
    plan = f"plan {n} waypoint{'' if n == 1 else 's'}"
    if v is None:
        return f"not connected   {plan}"
    m = v.state.mission
    if m is None or m.total == 0:
        return f"vehicle: no mission   {plan}   mode {v.state.mode or '--'}"
    return (f"vehicle: item {m.seq + 1}/{m.total} {m.state or ''}   {plan}   mode {v.state.mode or '--'}")


class MissionScreen(Screen[None]):
    """Waypoint table and mission operations; Escape (or ``m``) returns to the flight screen."""

    BINDINGS = [
        Binding("n", "add", "Add"),
        Binding("x", "remove", "Del"),
        Binding("e", "edit", "Edit"),
        Binding("left_square_bracket", "move(-1)", "Up", key_display="["),
        Binding("right_square_bracket", "move(1)", "Down", key_display="]"),
        Binding("u", "upload", "Upload"),
        Binding("f", "download", "Fetch"),
        Binding("c", "clear", "Clear"),
        Binding("S", "start", "Start"),
        Binding("v", "next_view", "View"),  # Mission -> Fence -> Rally (gcs.tui.fence_screen)
        Binding("w", "save_file", "Save"),
        Binding("o", "open_file", "Open"),
        Binding("escape,m", "back", "Back"),
    ]

    DEFAULT_CSS = """
    MissionScreen #progress {
        height: 1;
        padding: 0 1;
    }
    MissionScreen #waypoints {
        height: 1fr;
        border: round $primary;
    }
    MissionScreen #messages {
        height: 6;
        border: round $secondary;
    }
    """

    def __init__(self, session: Session) -> None:
        super().__init__()
        self.session = session

    @property
    def plan(self) -> MissionPlan:
        return self.session.plan

    def compose(self) -> ComposeResult:
        yield Header()
        yield Static(progress_text(self.session), id="progress", markup=False)
        yield DataTable(id="waypoints", cursor_type="row", zebra_stripes=True)
        yield Log(id="messages", max_lines=200)
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        self.sub_title = "mission"
        table = self.query_one("#waypoints", DataTable)
        table.border_title = "Waypoints (ENU m from home; Alt above home)"
        self.query_one("#messages", Log).border_title = "Messages"
        table.add_column(COLUMNS[0], width=1, key="current")
        table.add_columns(*COLUMNS[1:])
        self.redraw()
        self.set_interval(0.2, self._refresh_progress)

    def say(self, text: str) -> None:
        self.query_one("#messages", Log).write_line(text)

    def _refresh_progress(self) -> None:
        self.query_one("#progress", Static).update(progress_text(self.session))
        self._mark_current()

    def _current(self) -> int | None:
        v = self.session.vehicle
        m = v.state.mission if v is not None else None
        return m.seq if m is not None and m.total > 0 else None

    def redraw(self, select: int | None = None) -> None:
        """Rebuild the table from the plan (the cursor on ``select``, else where it was)."""
        table = self.query_one("#waypoints", DataTable)
        row = table.cursor_row if select is None else select
        table.clear()
        current = self._current()
        for i, w in enumerate(self.plan.waypoints):
            table.add_row("▶" if i == current else "", str(i + 1), w.command_name, f"{w.e_m:.2f}",
                          f"{w.n_m:.2f}", f"{w.u_m:.2f}", f"{w.hold_s:g}", key=str(i))
        if self.plan.waypoints:
            table.move_cursor(row=max(0, min(row, len(self.plan.waypoints) - 1)))

    def _mark_current(self) -> None:
        table = self.query_one("#waypoints", DataTable)
        current = self._current()
        for i in range(len(self.plan.waypoints)):
            mark = "▶" if i == current else ""
            if table.get_cell(str(i), "current") != mark:
                table.update_cell(str(i), "current", mark)

    def _selected(self) -> int | None:
        if not self.plan.waypoints:
            self.say("no waypoints: press n to add one")
            return None
        return self.query_one("#waypoints", DataTable).cursor_row

    # ------------------------------------------------------------------ editing

    def action_add(self) -> None:
        after = self.query_one("#waypoints", DataTable).cursor_row if self.plan.waypoints else None
        i = self.plan.add(after)
        self.redraw(select=i)
        self.action_edit(new=True)

    def action_remove(self) -> None:
        i = self._selected()
        if i is not None:
            self.plan.remove(i)
            self.redraw(select=i)

    def action_move(self, delta: int) -> None:
        i = self._selected()
        if i is not None:
            self.redraw(select=self.plan.move(i, delta))

    def action_edit(self, new: bool = False) -> None:
        """The waypoint form for the selected row; cancelling the form of a ``new`` waypoint removes it."""
        i = self._selected()
        if i is None:
            return
        w = self.plan.waypoints[i]
        form = FormScreen(f"Waypoint {i + 1}", [Field("e", "east m", f"{w.e_m:g}"), Field("n", "north m", f"{w.n_m:g}"),
                                                Field("u", "altitude m", f"{w.u_m:g}"),
                                                Field("hold", "hold s", f"{w.hold_s:g}")], parse_waypoint)

        def done(result: tuple[str, object] | None) -> None:
            if result is None and new:
                self.plan.remove(i)
                self.redraw(select=max(0, i - 1))
            if result is not None:
                wp = result[1]
                assert isinstance(wp, Waypoint)
                self.plan.set(i, e_m=wp.e_m, n_m=wp.n_m, u_m=wp.u_m, hold_s=wp.hold_s)
                self.redraw(select=i)

        self.app.push_screen(form, done)

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        event.stop()
        self.action_edit()

    # ------------------------------------------------------------------ vehicle

    def _op(self, what: str, call: Callable[[Vehicle], Awaitable[str | None]]) -> None:
        v = self.session.vehicle
        if v is None:
            self.say(f"{what}: not connected")
            return
        self.say(f"{what}…")
        self.run_worker(self._run_op(what, v, call), group="mission", exclusive=True, exit_on_error=False)

    async def _run_op(self, what: str, v: Vehicle, call: Callable[[Vehicle], Awaitable[str | None]]) -> None:
        try:
            detail = await call(v)
        except (GcsError, ValueError, OSError) as exc:
            self.say(f"{what}: {type(exc).__name__}: {exc}")
        except Exception as exc:  # never a traceback on screen
            self.say(f"{what}: unexpected {type(exc).__name__}: {exc}")
        else:
            self.say(f"{what}: done{'' if not detail else ' — ' + detail}")

    def action_upload(self) -> None:
        async def upload(v: Vehicle) -> str:
            home = v.state.home
            if home is None:
                raise GcsError("no HOME_POSITION from the vehicle yet: cannot place waypoints")
            if not self.plan.waypoints:
                raise ValueError("the plan is empty (use c to clear the vehicle's mission)")
            items = self.plan.to_items(home)
            await v.upload_mission(items)
            return f"{len(items)} items"

        self._op("upload", upload)

    def action_download(self) -> None:
        async def download(v: Vehicle) -> str:
            home = v.state.home
            if home is None:
                raise GcsError("no HOME_POSITION from the vehicle yet")
            items = await v.download_mission()
            self.session.plan = MissionPlan.from_items(items, home)
            self.redraw(select=0)
            return f"{len(items)} items"

        self._op("download", download)

    def action_clear(self) -> None:
        async def clear(v: Vehicle) -> None:
            await v.clear_mission()

        self._op("clear on vehicle", clear)

    def action_start(self) -> None:
        async def start(v: Vehicle) -> None:
            await v.start_mission()

        self._op("start mission", start)

    def action_save_file(self) -> None:
        file_dialogs.save_plan(self)

    def action_open_file(self) -> None:
        file_dialogs.open_plan(self)

    def action_next_view(self) -> None:
        from gcs.tui.fence_screen import FenceScreen

        self.app.switch_screen(FenceScreen(self.session))

    def action_back(self) -> None:
        self.app.pop_screen()
