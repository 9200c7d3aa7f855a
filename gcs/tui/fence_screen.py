"""The mission screen's Fence and Rally views (QGroundControl's Plan tabs): ``v`` on the mission screen shows
the fence, ``v`` again the rally points, once more the waypoints. The same keys act on the shown plan: ``n``
add, ``x`` delete, ``e`` (or Enter) edit, ``u`` upload, ``f`` fetch, ``c`` clear on the vehicle; Escape or ``m``
back to the flight screen. The plans live in the session (``session.fence``, ``session.rally``; ENU m from
home, as the waypoints) and the flight screen's track draws them.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, Log, Static

from gcs.client import GcsError, Vehicle
from gcs.client.geofence import FenceError, FenceShape
from gcs.client.state import Home
from gcs.tui.fence_models import FencePlan, RallyPlan, describe, parse_rally_point, parse_shape, shape_texts
from gcs.tui.forms import Field, FormScreen
from gcs.tui.session import Session
from link.mission import FENCE, RALLY


class PlanScreen(Screen[None]):
    """A table of one plan type and its vehicle operations (subclasses: what the rows and the form are)."""

    BINDINGS = [
        Binding("n", "add", "Add"),
        Binding("x", "remove", "Del"),
        Binding("e", "edit", "Edit"),
        Binding("u", "upload", "Upload"),
        Binding("f", "download", "Fetch"),
        Binding("c", "clear", "Clear"),
        Binding("v", "next_view", "View"),
        Binding("escape,m", "back", "Back"),
    ]
    DEFAULT_CSS = """
    PlanScreen #progress { height: 1; padding: 0 1; }
    PlanScreen #rows { height: 1fr; border: round $primary; }
    PlanScreen #messages { height: 6; border: round $secondary; }
    """
    name_ = ""  # "fence" / "rally"
    mission_type = FENCE
    columns: tuple[str, ...] = ()
    title_ = ""

    def __init__(self, session: Session) -> None:
        super().__init__()
        self.session = session

    # ------------------------------------------------------------------ what subclasses define
    def rows(self) -> list[tuple[str, ...]]:
        raise NotImplementedError

    def new_row(self, after: int | None) -> int:
        raise NotImplementedError

    def delete_row(self, i: int) -> None:
        raise NotImplementedError

    def form(self, i: int) -> FormScreen:
        raise NotImplementedError

    def store(self, i: int, value: Any) -> None:
        raise NotImplementedError

    def plan_items(self, home: Home) -> list[Any]:
        raise NotImplementedError

    def load(self, items: list[Any], home: Home) -> None:
        raise NotImplementedError

    # ------------------------------------------------------------------ the screen
    def compose(self) -> ComposeResult:
        yield Header()
        yield Static(self._progress(), id="progress", markup=False)
        yield DataTable(id="rows", cursor_type="row", zebra_stripes=True)
        yield Log(id="messages", max_lines=200)
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        self.sub_title = f"mission: {self.name_} (v: next plan)"
        table = self.query_one("#rows", DataTable)
        table.border_title = self.title_
        self.query_one("#messages", Log).border_title = "Messages"
        table.add_columns(*self.columns)
        self.redraw()

    def _progress(self) -> str:
        n = len(self.rows())
        where = "not connected" if self.session.vehicle is None else "connected"
        return f"{where}   {self.name_} plan: {n} row{'' if n == 1 else 's'}   (v: Mission -> Fence -> Rally)"

    def say(self, text: str) -> None:
        self.query_one("#messages", Log).write_line(text)

    def redraw(self, select: int | None = None) -> None:
        table = self.query_one("#rows", DataTable)
        row = table.cursor_row if select is None else select
        table.clear()
        rows = self.rows()
        for i, r in enumerate(rows):
            table.add_row(str(i + 1), *r, key=str(i))
        if rows:
            table.move_cursor(row=max(0, min(row, len(rows) - 1)))
        self.query_one("#progress", Static).update(self._progress())

    def _selected(self) -> int | None:
        if not self.rows():
            self.say(f"no {self.name_} rows: press n to add one")
            return None
        return self.query_one("#rows", DataTable).cursor_row

    def action_add(self) -> None:
        after = self.query_one("#rows", DataTable).cursor_row if self.rows() else None
        i = self.new_row(after)
        self.redraw(select=i)
        self.action_edit(new=True)

    def action_remove(self) -> None:
        i = self._selected()
        if i is not None:
            self.delete_row(i)
            self.redraw(select=i)

    def action_edit(self, new: bool = False) -> None:
        i = self._selected()
        if i is None:
            return

        def done(result: tuple[str, object] | None) -> None:
            if result is None and new:
                self.delete_row(i)
                self.redraw(select=max(0, i - 1))
            elif result is not None:
                self.store(i, result[1])
                self.redraw(select=i)

        self.app.push_screen(self.form(i), done)

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        event.stop()
        self.action_edit()

    def _op(self, what: str, call: Callable[[Vehicle, Home], Awaitable[str | None]]) -> None:
        v = self.session.vehicle
        if v is None:
            self.say(f"{what}: not connected")
            return
        self.say(f"{what}…")

        async def run() -> None:
            try:
                home = v.state.home
                if home is None:
                    raise GcsError("no HOME_POSITION from the vehicle yet")
                detail = await call(v, home)  # type: ignore[arg-type]
            except (GcsError, ValueError, OSError) as exc:  # FenceError is a ValueError
                self.say(f"{what}: {type(exc).__name__}: {exc}")
            except Exception as exc:  # never a traceback on screen
                self.say(f"{what}: unexpected {type(exc).__name__}: {exc}")
            else:
                self.say(f"{what}: done{'' if not detail else ' — ' + detail}")

        self.run_worker(run(), group="mission", exclusive=True, exit_on_error=False)

    def action_upload(self) -> None:
        async def upload(v: Vehicle, home: Home) -> str:
            items = self.plan_items(home)  # FenceError before anything is sent
            if not items:
                raise ValueError(f"the {self.name_} plan is empty (use c to clear the vehicle's)")
            await v.upload_mission(items, mission_type=self.mission_type)
            return f"{len(items)} items"

        self._op(f"upload {self.name_}", upload)

    def action_download(self) -> None:
        async def download(v: Vehicle, home: Home) -> str:
            items = await v.download_mission(mission_type=self.mission_type)
            self.load(items, home)
            self.redraw(select=0)
            return f"{len(items)} items"

        self._op(f"fetch {self.name_}", download)

    def action_clear(self) -> None:
        async def clear(v: Vehicle, home: Home) -> None:
            await v.clear_mission(mission_type=self.mission_type)

        self._op(f"clear {self.name_} on vehicle", clear)

    def action_next_view(self) -> None:
        from gcs.tui.mission import MissionScreen

        nxt = RallyScreen(self.session) if isinstance(self, FenceScreen) else MissionScreen(self.session)
        self.app.switch_screen(nxt)

    def action_back(self) -> None:
        self.app.pop_screen()


class FenceScreen(PlanScreen):
    """The fence: inclusion / exclusion circles and polygons."""

    name_, mission_type, title_ = "fence", FENCE, "Fence (ENU m from home; a vehicle checks every region)"
    columns = ("#", "kind", "centre E, N m", "size")

    @property
    def plan(self) -> FencePlan:
        return self.session.fence

    def rows(self) -> list[tuple[str, ...]]:
        return [describe(s) for s in self.plan.shapes]

    def new_row(self, after: int | None) -> int:
        return self.plan.add(after)

    def delete_row(self, i: int) -> None:
        del self.plan.shapes[i]

    def form(self, i: int) -> FormScreen:
        t = shape_texts(self.plan.shapes[i])
        return FormScreen(f"Fence region {i + 1}", [
            Field("kind", "incl / excl", t["kind"]), Field("centre", "circle centre E,N m", t["centre"]),
            Field("radius", "circle radius m", t["radius"]),
            Field("vertices", "polygon E,N; E,N; …", t["vertices"])], parse_shape)

    def store(self, i: int, value: Any) -> None:
        assert isinstance(value, FenceShape)
        self.plan.shapes[i] = value

    def plan_items(self, home: Home) -> list[Any]:
        try:
            return self.plan.to_items(home)
        except FenceError as exc:
            raise ValueError(f"not sent: {exc}") from None

    def load(self, items: list[Any], home: Home) -> None:
        self.session.fence = FencePlan.from_items(items, home)


class RallyScreen(PlanScreen):
    """Rally points: where RTL may go instead of home (the closest one)."""

    name_, mission_type, title_ = "rally", RALLY, "Rally points (ENU m from home; Alt above home)"
    columns = ("#", "E m", "N m", "Alt m")

    @property
    def plan(self) -> RallyPlan:
        return self.session.rally

    def rows(self) -> list[tuple[str, ...]]:
        return [(f"{e:.2f}", f"{n:.2f}", f"{a:.2f}") for e, n, a in self.plan.points]

    def new_row(self, after: int | None) -> int:
        return self.plan.add(after)

    def delete_row(self, i: int) -> None:
        del self.plan.points[i]

    def form(self, i: int) -> FormScreen:
        e, n, a = self.plan.points[i]
        return FormScreen(f"Rally point {i + 1}", [Field("e", "east m", f"{e:g}"), Field("n", "north m", f"{n:g}"),
                                                   Field("alt", "altitude m", f"{a:g}")], parse_rally_point)

    def store(self, i: int, value: Any) -> None:
        self.plan.points[i] = value

    def plan_items(self, home: Home) -> list[Any]:
        try:
            return self.plan.to_items(home)
        except FenceError as exc:
            raise ValueError(f"not sent: {exc}") from None

    def load(self, items: list[Any], home: Home) -> None:
        self.session.rally = RallyPlan.from_items(items, home)
