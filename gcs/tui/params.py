"""The params screen: every parameter of the vehicle, a search box, edit with validation. Under HIL the
parameters of the component that streams WIND_COV (the bridge, compid 25: `SIM_WIND_*`) are listed too,
with their component in the `comp` column, and set there.

The list comes from PARAM_REQUEST_LIST when the screen opens (``r`` reloads); while it downloads the message
line counts ``received / total`` (PX4 SIH has about 950 parameters), and says how long the download took.
Nothing here knows a parameter's name: any vehicle's set is listed. Enter on a row opens a form;
the value is checked here (a finite number; an integer for integer types) and then by the vehicle, whose
refusal (PARAM_ERROR, or the old value echoed back) is shown in the message line.
"""

from __future__ import annotations

import time

from textual.app import ComposeResult
from textual.binding import Binding
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, Input, Static

from gcs.client import GcsError
from gcs.tui import file_dialogs
from gcs.tui.forms import Field, FormScreen
from gcs.tui.models import parse_number
from gcs.tui.session import Session
from link.dialect import mav
from link.profile import LAW_PARAM

AUTOPILOT_COMPID = mav.MAV_COMP_ID_AUTOPILOT1  # 1

#: s between two updates of the download's progress line.
PROGRESS_PERIOD_S = 0.1

#: MAV_PARAM_TYPE values that hold floats.
FLOAT_TYPES = (mav.MAV_PARAM_TYPE_REAL32, mav.MAV_PARAM_TYPE_REAL64)


def type_name(ptype: int | None) -> str:
    if ptype is None:
        return "?"
    entry = mav.enums["MAV_PARAM_TYPE"].get(ptype)
    return entry.name.removeprefix("MAV_PARAM_TYPE_") if entry is not None else str(ptype)


def format_value(value: float, ptype: int | None) -> str:
    return f"{value:g}" if ptype in FLOAT_TYPES or ptype is None else str(int(value))


def parse_param_value(text: str, ptype: int | None) -> float:
    """Form text -> the value to send; ValueError for non-numbers, NaN/inf, and fractions for int types."""
    value = parse_number(text, "value")
    if ptype not in FLOAT_TYPES and ptype is not None and not value.is_integer():
        raise ValueError(f"value: {type_name(ptype)} takes a whole number, got {text.strip()!r}")
    return value


def matches(name: str, query: str) -> bool:
    """Case-insensitive substring search (``"law"`` finds ``CTL_LAW``)."""
    return query.strip().lower() in name.lower()


class ParamsScreen(Screen[None]):
    """Parameter list with search and edit; Escape (or ``p``) returns to the flight screen."""

    BINDINGS = [
        Binding("r", "reload", "Reload"),
        Binding("slash", "search", "Search", key_display="/"),
        Binding("w", "save_file", "Save"),
        Binding("o", "load_file", "Load"),
        Binding("D", "diff_file", "Diff"),
        Binding("escape,p", "back", "Back"),
    ]

    DEFAULT_CSS = """
    ParamsScreen #search {
        height: 1;
        border: none;
        padding: 0 1;
    }
    ParamsScreen #params {
        height: 1fr;
        border: round $primary;
    }
    ParamsScreen #message {
        height: 2;
        padding: 0 1;
    }
    """

    def __init__(self, session: Session) -> None:
        super().__init__()
        self.session = session
        self.values: dict[str, float] = {}
        self.component_of: dict[str, int] = {}  # name -> the component that owns it (1 autopilot, 25 HIL bridge)

    def compose(self) -> ComposeResult:
        yield Header()
        yield Input(placeholder="search (/): any part of a name, any case", id="search")
        yield DataTable(id="params", cursor_type="row", zebra_stripes=True)
        yield Static("", id="message", markup=False)
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        self.sub_title = "params"
        table = self.query_one("#params", DataTable)
        table.add_columns("name", "value", "type", "comp")
        table.border_title = "Parameters (Enter: edit)"
        table.focus()
        self.action_reload()

    def say(self, text: str) -> None:
        self.query_one("#message", Static).update(text)

    def action_reload(self) -> None:
        v = self.session.vehicle
        if v is None:
            self.say("not connected")
            return
        self.say("loading parameters…")
        started_s = time.monotonic()
        loading: list[int | None] = [None]  # the component whose list is downloading (None: the autopilot)

        def show_progress() -> None:
            progress = v.param.list_progress(component=loading[0])
            if progress is not None:
                got, total = progress
                of = "" if loading[0] is None else f"component {loading[0]}'s "
                self.say(f"loading {of}parameters… {got} / {'?' if total is None else total}")

        ticker = self.set_interval(PROGRESS_PERIOD_S, show_progress)

        async def load() -> None:
            try:
                values = await v.get_all_params()
            except GcsError as exc:
                self.say(f"parameter list failed: {exc}")
                return
            owner = dict.fromkeys(values, AUTOPILOT_COMPID)
            note = ""
            wind = v.wind_component  # under HIL the simulator's bridge has the SIM_WIND_* parameters
            if wind is not None and wind != AUTOPILOT_COMPID:
                loading[0] = wind
                try:
                    more = await v.get_all_params(component=wind)
                except GcsError as exc:
                    note = f" (component {wind}'s list failed: {exc})"
                else:
                    for name, value in more.items():
                        if name not in values:  # the autopilot's wins a name both have
                            values[name], owner[name] = value, wind
                    note = f" ({len(more)} of component {wind})"
            elapsed_s = time.monotonic() - started_s
            self.session.law_available = LAW_PARAM in values and owner[LAW_PARAM] == AUTOPILOT_COMPID
            self.values, self.component_of = values, owner
            self.redraw()
            self.say(f"{len(self.values)} parameters{note}, downloaded in {elapsed_s:.1f} s")

        async def load_then_stop() -> None:
            try:
                await load()
            finally:
                ticker.stop()

        self.run_worker(load_then_stop(), group="params", exclusive=True, exit_on_error=False)

    def redraw(self) -> None:
        table = self.query_one("#params", DataTable)
        v = self.session.vehicle
        query = self.query_one("#search", Input).value
        table.clear()
        for name in sorted(self.values):
            if matches(name, query):
                comp = self.component_of.get(name, AUTOPILOT_COMPID)
                ptype = v.param_type(name, component=comp) if v is not None else None
                table.add_row(name, format_value(self.values[name], ptype), type_name(ptype), str(comp), key=name)

    def on_input_changed(self, event: Input.Changed) -> None:
        if event.input.id == "search":
            self.redraw()
            shown = self.query_one("#params", DataTable).row_count
            self.say(f"{shown} of {len(self.values)} parameters match {event.value!r}" if event.value
                     else f"{len(self.values)} parameters")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "search":
            self.query_one("#params", DataTable).focus()

    def action_search(self) -> None:
        self.query_one("#search", Input).focus()

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        event.stop()
        name = str(event.row_key.value)
        v = self.session.vehicle
        ptype = v.param_type(name, component=self.component_of.get(name)) if v is not None else None
        form = FormScreen(f"{name} ({type_name(ptype)})",
                          [Field("value", "value", format_value(self.values.get(name, 0.0), ptype))],
                          lambda texts: parse_param_value(texts["value"], ptype), buttons=[("set", "Set")])
        self.app.push_screen(form, lambda result: self._set(name, result))

    def _set(self, name: str, result: tuple[str, object] | None) -> None:
        v = self.session.vehicle
        if result is None:
            return
        if v is None:
            self.say("not connected")
            return
        value = float(result[1])  # type: ignore[arg-type]
        self.say(f"setting {name} = {value:g}…")

        async def set_it() -> None:
            try:
                await v.set_param(name, value, component=self.component_of.get(name))
            except GcsError as exc:
                self.say(f"FAILED: {exc}")
                return
            self.values[name] = value
            self.redraw()
            self.say(f"{name} = {value:g} (confirmed by the vehicle)")

        self.run_worker(set_it(), group="params", exclusive=True, exit_on_error=False)

    def action_save_file(self) -> None:
        file_dialogs.save_params(self)

    def action_load_file(self) -> None:
        file_dialogs.load_params_file(self)

    def action_diff_file(self) -> None:
        file_dialogs.diff_params_file(self)

    def action_back(self) -> None:
        self.app.pop_screen()
